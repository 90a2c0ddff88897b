"""Campaign engine: scenario and campaign files, sampling, fan-out, datasets, statistics, reports.

The engine knows no physics: it builds run records through :mod:`mc.inputs.scenario`
and hands them to :func:`core.sim.simulate_batch`.
"""
from ._version import __version__  # noqa: F401

from .errors import InputError  # noqa: F401
from .inputs.scenario import load_scenario  # noqa: F401
from .engine.run import run_campaign  # noqa: F401
from .dataset import load_dataset  # noqa: F401
