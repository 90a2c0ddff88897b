"""Inputs: scenario files, campaign files, distributions, sampling and the ``[navigation]`` section.

Everything a run is made of is read and validated here, and mapped to the run records the kernels
fly (:meth:`mc.inputs.scenario.Scenario.records`, :class:`mc.inputs.campaign.RecordBuilder`).
Nothing here knows the engine, the statistics or the report.
"""
