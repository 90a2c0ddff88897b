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
import sys

from ..errors import InputError
from . import budget, compare, reach, report, run, simulate

#: the sub-command modules, in the order ``--help`` lists them
COMMANDS = (simulate, run, report, compare, reach, budget)


def build_parser():
    p = argparse.ArgumentParser(prog="python -m mc", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for mod in COMMANDS:
        mod.register(sub)
    return p


def main(argv=None):
    """Run ``python -m mc`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    0 done, 2 bad input (one ``error:`` line on stderr, nothing written), 130 interrupted; a
    sub-command may return others (``run``: 1 when a worker died).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args) or 0
    except InputError as e:
        print(f"error: {e.line()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
