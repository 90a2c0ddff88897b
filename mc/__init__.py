"""Campaigns: scenario and campaign files, sampling, fan-out, datasets, statistics, reports.

The package in layers, each importing only the ones below it (``docs/development.md``):
:mod:`mc.cli` -> :mod:`mc.report` -> :mod:`mc.studies` -> :mod:`mc.analysis` | :mod:`mc.engine` ->
:mod:`mc.inputs` -> :mod:`mc.dataset` -> :mod:`core`.  The engine knows no physics: it builds run
records through :mod:`mc.inputs.scenario` and hands them to the flight core
(:mod:`mc.engine.single`).

This module is the facade: :func:`load_scenario`, :func:`run_campaign`, :func:`load_dataset`,
:class:`InputError` (and ``__version__``).
"""
from . import _start

_start.hold()  # Ctrl-C while `python -m mc` imports its modules: held until the command line is read

from ._version import __version__  # noqa: F401,E402
from .errors import InputError  # noqa: F401,E402
from .inputs.scenario import load_scenario  # noqa: F401,E402
from .engine.run import run_campaign  # noqa: F401,E402
from .dataset import load_dataset  # noqa: F401,E402
