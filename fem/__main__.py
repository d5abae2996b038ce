"""``python -m fem``: the fem command line."""

import sys

from .cli import main

sys.exit(main())
