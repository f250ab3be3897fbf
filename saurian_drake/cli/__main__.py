"""`python -m saurian_drake.cli`: the `saurian` command."""

import sys

from saurian_drake.cli import main

sys.exit(main())
