"""``python3 -m benchmarks.space_time``: see :mod:`benchmarks.space_time.cli`."""

import sys

from .cli import main

r = main()
sys.exit(r if isinstance(r, int) else 0)
