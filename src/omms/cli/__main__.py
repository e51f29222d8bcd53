"""``python -m omms.cli``: the command line (omms.cli.main), as ``omms`` and ``python -m omms``."""
import sys

from . import main

sys.exit(main())
