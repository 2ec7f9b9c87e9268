"""``python -m mjassist`` is the ``mjassist`` command."""

import sys

from mjassist.cli import main

sys.exit(main())
