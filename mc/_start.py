"""Ctrl-C while ``python -m mc`` (or ``airlaunch-mc``) starts: held until the command line is read.

:func:`hold` (called first thing by ``mc/__init__.py``) holds SIGINT while the package imports numpy and
numba -- numpy turns a KeyboardInterrupt inside its C extension into an ImportError with a page of
advice, and some extensions leave Python to kill itself with SIGINT at exit -- and :func:`end` (called
by :func:`mc.cli.main` once the command line is read) gives Python its handler back and says whether a
Ctrl-C came meanwhile (the command then exits 130 with one line).  Only when the process is the
command: an import of the package by other code (a notebook, pytest) is as usual.
"""
import sys

_HELD = []
_HOLDING = [False]


def hold():
    """Hold Ctrl-C if this process is ``python -m mc`` or ``airlaunch-mc`` and Python's handler is in place."""
    if not (sys.argv[:1] == ["-m"] or sys.argv[0].endswith("airlaunch-mc")):
        return
    import signal

    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, lambda signum, frame: _HELD.append(signum))
        _HOLDING[0] = True


def end():
    """End the hold (Python's handler again); True if a Ctrl-C came while it held."""
    if not _HOLDING[0]:
        return False
    import signal

    signal.signal(signal.SIGINT, signal.default_int_handler)
    _HOLDING[0] = False
    return bool(_HELD)
