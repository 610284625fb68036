"""``python -m fov figures ...``."""

import sys

from .figures import main

sys.exit(main())
