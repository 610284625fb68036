"""``python -m fov ARGS``: the ``fov`` command (every Rust subcommand, plus ``figures`` and
``animate``), as the ``fov`` console script."""

import sys

from ._cli import main

sys.exit(main())
