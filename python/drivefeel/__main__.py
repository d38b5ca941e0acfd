"""`python -m drivefeel` is the `drivefeel` command."""

import sys

from drivefeel.cli import main

sys.exit(main())
