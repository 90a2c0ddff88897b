"""Options every sub-command of ``python -m mc`` shares."""
from __future__ import annotations

#: the help text of every sub-command's ``--quiet``
QUIET_HELP = ("print nothing but errors and warnings (stderr): the files written and the exit status are the "
              "result; what --json asks for is still printed")


def add_quiet(parser):
    """Give a sub-command's parser the ``--quiet`` every sub-command has.

    ``--quiet`` means quiet: nothing on stdout and no progress on stderr; errors and warnings
    still go to stderr and the exit status is the same.  What ``--json`` asks for (``simulate``,
    ``rerun``) is still printed: it is the command's output, not its chatter.
    """
    parser.add_argument("--quiet", action="store_true", help=QUIET_HELP)
