"""``python -m mobman``: see :mod:`mobman.cli`."""

import sys

from .cli import main

sys.exit(main())
