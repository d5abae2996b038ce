import sys

from afmconfocal.cli import main

sys.exit(main())
