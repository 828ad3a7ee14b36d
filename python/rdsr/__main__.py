"""``python -m rdsr``: the same as the ``rdsr`` command."""

import sys

from rdsr.cli import main

sys.exit(main())
