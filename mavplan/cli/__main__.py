"""``python -m mavplan.cli``: the ``mavplan`` command."""

import sys

from mavplan.cli.app import main

if __name__ == "__main__":
    sys.exit(main())
