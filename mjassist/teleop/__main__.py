"""``python -m mjassist.teleop [options]`` is ``mjassist teleop [options]``."""

import sys

from mjassist.cli import main


def run(argv: list[str]) -> int:
    flags = [a for a in argv if a in ("-v", "--verbose")]
    return main([*flags, "teleop", *(a for a in argv if a not in flags)])


sys.exit(run(sys.argv[1:]))
