"""The campaign engine: a campaign's runs flown into a dataset, locally or on a Dask cluster.

:mod:`~mc.engine.run` (:func:`~mc.engine.run.run_campaign`: draw every input, fan the parts out,
write the dataset), :mod:`~mc.engine.planning` (the output directory, the options, the tasks),
:mod:`~mc.engine.worker` (a task: records built, flown, a part written; shared by both backends),
:mod:`~mc.engine.jobs` (``--jobs auto``), :mod:`~mc.engine.dask` (the Dask backend),
:mod:`~mc.engine.rerun` (``mc rerun``) and :mod:`~mc.engine.single` (one run, the kernels' entry
points).  The engine knows no physics: it builds run records through :mod:`mc.inputs` and hands
them to the flight core.
"""
