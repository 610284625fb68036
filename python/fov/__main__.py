"""``python -m fov figures ...`` and ``python -m fov animate ...``."""

import sys

from ._cli import main

sys.exit(main())
