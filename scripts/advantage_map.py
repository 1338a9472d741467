#!/usr/bin/env python
"""Map where quantum rejection sampling pays (the same as ``qbrl advantage``).

    python scripts/advantage_map.py --quick                   # the small CI version (< 2 min)
    nice -n 10 python scripts/advantage_map.py --out advantage/full --progress   # the full map
    python scripts/advantage_map.py --suite "size;tiger" --json

See ``qbrl/experiments/advantage.py`` for what a row measures, ``docs/advantage.md`` for a run.
"""

from __future__ import annotations

import sys

from qbrl.commands.advantage import main

if __name__ == "__main__":  # the guard matters: the process pool starts workers by spawning
    sys.exit(main())
