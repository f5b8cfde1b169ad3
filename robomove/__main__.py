"""``python -m robomove``."""

import sys

from robomove.cli import main

sys.exit(main())
