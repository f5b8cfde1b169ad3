"""``python -m robomove``."""

import sys

try:
    from robomove.cli import main
except KeyboardInterrupt:  # Ctrl-C while Python loads the command line
    sys.exit(130)

sys.exit(main())
