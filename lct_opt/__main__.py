"""``python -m lct_opt`` is ``lct-opt``."""

import sys

from lct_opt.cli.main import main

sys.exit(main())
