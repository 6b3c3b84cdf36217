"""``python -m sbw_design`` = the ``sbw-design`` console script."""

import sys

from sbw_design.cli.app import main

sys.exit(main())
