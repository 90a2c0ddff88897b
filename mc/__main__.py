import sys

from .cli import main  # a Ctrl-C while the modules load is held until main() starts (mc._HELD_AT_START)

code = main()
import signal  # noqa: E402

signal.signal(signal.SIGINT, signal.SIG_IGN)  # the command is over: a late Ctrl-C does not change its status
sys.exit(code)
