"""``python -m lddaemon``: the control daemon (see lddaemon.daemon.main)."""

import sys

from lddaemon.daemon.main import main

sys.exit(main())
