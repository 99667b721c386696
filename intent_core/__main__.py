"""``python -m intent_core``."""

import sys

from intent_core.cli import main

sys.exit(main())
