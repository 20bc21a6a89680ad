"""``python -m softact``: the same as the ``softact`` command."""

import sys

from softact.cli import main

if __name__ == "__main__":      # importing the module (e.g. for the API reference) runs nothing
    sys.exit(main())
