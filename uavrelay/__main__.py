"""``python -m uavrelay`` is the ``uavrelay`` command."""

import sys

from .cli import main

if __name__ == "__main__":  # spawned planning workers import this module as __mp_main__
    sys.exit(main())
