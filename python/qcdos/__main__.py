"""``python -m qcdos``: the same as the ``qcdos`` console script."""

import sys

from .cli import main

sys.exit(main())
