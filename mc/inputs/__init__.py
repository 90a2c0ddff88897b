"""Inputs: scenario files, campaign files, distributions, sampling and the ``[navigation]`` section.

Everything a run is made of is read and validated here, and mapped to the run records the kernels
fly (:meth:`mc.inputs.scenario.Scenario.records`, :class:`mc.inputs.campaign.RecordBuilder`).
Validation reads one way, the scenario first: :mod:`mc.inputs.scenario` makes a complete,
validated :class:`mc.inputs.scenario.Scenario` (with a campaign's overrides set), and
:mod:`mc.inputs.campaign` validates the campaign file against it, asking it every question about a
parameter; the scenario module imports nothing from the campaign module.  Nothing here knows the
engine, the statistics or the report.
"""
