"""``python -m sim_robot``: see :mod:`sim_robot.main`."""

import sys

from .main import main

sys.exit(main())
