#!/usr/bin/env python3
"""Soak run: an accelerated hour of 100 Hz driving through the Monitor, then 60 s through the node.

Usage: ``PYTHONPATH=. python tools/soak.py [--quick] [--drive-seconds S] [--node-seconds S]``.
Prints the memory and counting figures (benchmarks.soak).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.soak import main

if __name__ == "__main__":
    sys.exit(main())
