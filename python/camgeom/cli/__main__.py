"""``python -m camgeom.cli``: the camgeom command."""

import sys

from . import main

sys.exit(main())
