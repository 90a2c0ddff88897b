"""Studies: things that fly (or solve) several runs and compare them.

:mod:`~mc.studies.budget` (``mc budget``: the runs of an error-budget family).
"""
