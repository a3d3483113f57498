"""``python -m jaxevo``: the same command line as ``jaxevo``."""

import sys

from jaxevo.cli import main

sys.exit(main())
