"""``python -m softact``: the same as the ``softact`` command."""

import sys

from softact.cli import main

sys.exit(main())
