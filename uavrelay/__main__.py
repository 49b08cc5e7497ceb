"""``python -m uavrelay`` is the ``uavrelay`` command."""

import sys

from .cli import main

sys.exit(main())
