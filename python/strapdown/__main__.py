"""``python -m strapdown``: the same command line as ``strapdown``."""

import sys

from .cli import main

sys.exit(main())
