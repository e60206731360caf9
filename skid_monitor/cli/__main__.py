"""``python -m skid_monitor …`` is the ``skid-monitor`` command line."""

import sys

from skid_monitor.cli import main

sys.exit(main())
