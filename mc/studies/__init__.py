"""Studies: things that fly (or solve) several runs and compare them.

:mod:`~mc.studies.compare_methods` (``mc compare``: the guidance methods and the optimal reference
on one scenario), :mod:`~mc.studies.optimal_reference` (a scenario's optimal reference, over the
CasADi solver of :mod:`core.optimal`), :mod:`~mc.studies.eguidance_design` (E guidance's
coefficients), :mod:`~mc.studies.reach` (``mc reach``: the free optimum over a grid campaign) and
:mod:`~mc.studies.budget` (``mc budget``: the runs of an error-budget family).  They fly through
the engine and read through the analysis; the report does not import them.
"""
