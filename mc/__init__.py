"""Campaigns: scenario and campaign files, sampling, fan-out, datasets, statistics, reports.

The package in layers, each importing only the ones below it (``docs/development.md``):
:mod:`mc.cli` -> :mod:`mc.report` -> :mod:`mc.studies` -> :mod:`mc.analysis` | :mod:`mc.engine` ->
:mod:`mc.inputs` -> :mod:`mc.dataset` -> :mod:`core`.  The engine knows no physics: it builds run
records through :mod:`mc.inputs.scenario` and hands them to the flight core
(:mod:`mc.engine.single`).

This module is the facade: :func:`load_scenario`, :func:`run_campaign`, :func:`load_dataset`,
:class:`InputError` (and ``__version__``).
"""
import sys as _sys

from ._version import __version__  # noqa: F401

#: a Ctrl-C held while ``python -m mc`` (or ``airlaunch-mc``) imports its modules: the imports are not
#: interrupted half-way (numpy turns a KeyboardInterrupt inside its C extension into an ImportError with a
#: page of advice; some extensions leave Python to kill itself with SIGINT at exit); :func:`mc.cli.main`
#: ends the hold and exits 130 with one line if one came.  An import of the package by other code is as usual.
_HELD_AT_START = []
_HOLDING_AT_START = False
if _sys.argv[:1] == ["-m"] or _sys.argv[0].endswith("airlaunch-mc"):
    import signal as _signal

    if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
        _signal.signal(_signal.SIGINT, lambda signum, frame: _HELD_AT_START.append(signum))
        _HOLDING_AT_START = True

from .errors import InputError  # noqa: F401,E402
from .inputs.scenario import load_scenario  # noqa: F401,E402
from .engine.run import run_campaign  # noqa: F401,E402
from .dataset import load_dataset  # noqa: F401,E402


def _end_start_hold():
    """End the hold of Ctrl-C over the start (Python's handler again); True if a Ctrl-C came meanwhile."""
    global _HOLDING_AT_START
    if not _HOLDING_AT_START:
        return False
    import signal

    signal.signal(signal.SIGINT, signal.default_int_handler)
    _HOLDING_AT_START = False
    return bool(_HELD_AT_START)
