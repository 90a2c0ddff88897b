"""Inputs: scenario files, campaign files, distributions, sampling and the ``[navigation]`` section.

Scenario files of schema version 1 (the thesis's stages, a carrier's release, a circular target:
:mod:`mc.inputs.scenario`) and of schema version 2 (engine sets, an event sequence, a pad or a
carrier, a target by its elements: :mod:`mc.inputs.launcher`, registered with the first).
Everything a run is made of is read and validated here, and mapped to the run records the kernels
fly (:meth:`mc.inputs.scenario.Scenario.records`, :class:`mc.inputs.campaign.RecordBuilder`).
Validation reads one way, the scenario first: :mod:`mc.inputs.scenario` makes a complete,
validated :class:`mc.inputs.scenario.Scenario` (with a campaign's overrides set), and
:mod:`mc.inputs.campaign` validates the campaign file against it, asking it every question about a
parameter; the scenario module imports nothing from the campaign module.  Nothing here knows the
engine, the statistics or the report.
"""
from . import launcher  # noqa: E402,F401  (registers the scenarios of schema version 2)
