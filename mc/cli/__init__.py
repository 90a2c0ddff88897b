"""Command line: ``python -m mc COMMAND ...``.

One module per sub-command, each with ``register(subparsers)`` (which sets the sub-command's
``func``): :mod:`~mc.cli.simulate` (``simulate``), :mod:`~mc.cli.run` (``run``, ``rerun``),
:mod:`~mc.cli.report` (``report``), :mod:`~mc.cli.compare` (``compare``), :mod:`~mc.cli.reach`
(``reach``), :mod:`~mc.cli.budget` (``budget``).  Each imports the engine, the studies and the
report when its command runs, not when the parser is built.

Bad input prints one line ``error: FILE: KEY: problem`` and exits with status 2,
writing nothing.

``--quiet``, on every sub-command, means quiet: nothing on stdout and no progress on stderr;
errors and warnings still go to stderr and the exit status is the same.  What ``--json`` asks
for (``simulate``, ``rerun``) is still printed: it is the command's output, not its chatter.
"""
from __future__ import annotations

import argparse
import re
import sys

from ..errors import InputError
from . import budget, compare, reach, report, run, simulate

#: the sub-command modules, in the order ``--help`` lists them
COMMANDS = (simulate, run, report, compare, reach, budget)


class Parser(argparse.ArgumentParser):
    """argparse with bad options as one line, ``error: command line: OPTION: problem`` (exit status 2),
    like every other bad input (no usage block; ``--help`` shows it)."""

    def error(self, message):
        m = re.match(r"argument (\S+?)(?:/\S+)?: (.*)$", message, re.S)
        if m:
            opt = m.group(1)
            opt = {"dataset": "DATASET", "campaign": "CAMPAIGN", "scenario": "SCENARIO", "file": "FILE",
                   "command": "COMMAND"}.get(opt, opt)
            what = m.group(2)
            t = re.match(r"invalid (int|float) value: (.*)$", what)
            if t:
                what = f"must be {'an integer' if t.group(1) == 'int' else 'a number'}, got {t.group(2)}"
            message = f"{opt}: {what}"
        message = " ".join(message.split())
        self.exit(2, f"error: command line: {message} (python -m mc {self._cmd()}--help)\n")

    def _cmd(self):
        parts = self.prog.split()
        return f"{parts[-1]} " if len(parts) > 3 else ""


def build_parser():
    p = Parser(prog="python -m mc", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for mod in COMMANDS:
        mod.register(sub)
    return p


def main(argv=None):
    """Run ``python -m mc`` with ``argv``; see :func:`_main`.  An interrupted command exits 130 as it says."""
    code = _main(argv)
    if code == 130:
        _forget_interrupt()
    return code


def _forget_interrupt():
    """Python kills itself with SIGINT at exit (status -2 instead of 130) when a KeyboardInterrupt was raised
    inside code a C extension ran with ``PyRun_String`` (Cython modules do while they import): a Ctrl-C during
    ``import pandas`` that this command handled.  A successful ``PyRun_SimpleString`` clears that flag."""
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):
        pass


def _main(argv=None):
    """Run ``python -m mc`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    0 done, 2 bad input (one ``error:`` line on stderr, nothing written), 130 interrupted, 1 an
    environment failure once the command had started (an unwritable or full disk, no memory: one
    ``error:`` line); a sub-command may return others (``run``: 1 when a worker died).
    """
    from .._start import end as _end_start_hold

    started = "mc: interrupted while starting; nothing was written"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)  # (--help and a bad option exit here)
    except KeyboardInterrupt:
        _end_start_hold()
        print(f"error: {started}", file=sys.stderr)
        return 130
    if _end_start_hold():  # a Ctrl-C held while the modules loaded and the command line was read
        print(f"error: {started}", file=sys.stderr)
        return 130
    try:
        return args.func(args) or 0
    except InputError as e:
        print(f"error: {e.line()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"error: mc {args.command}: interrupted; no output is left half-written", file=sys.stderr)
        return 130
    except OSError as e:  # the environment failed mid-way (checked up front, a path is bad input: status 2)
        where = e.filename or "mc " + args.command
        print(f"error: {where}: {e.strerror or e}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"error: mc {args.command}: out of memory", file=sys.stderr)
        return 1
