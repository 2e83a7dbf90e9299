"""``python -m sins_ukf_core.study ...``: the same as the console script ``sins-ukf-study``."""

import sys

from .cli import main

sys.exit(main())
