"""``python -m camgeom``: the camgeom command."""

import sys

from .cli import main

sys.exit(main())
