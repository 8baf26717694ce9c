"""``python -m quadcosim``: the same as the ``quadcosim`` command."""

import sys

from .cli import main

sys.exit(main())
