"""``python -m fem``: the fem command line."""

import sys

from fem.apps.cli import main

sys.exit(main())
