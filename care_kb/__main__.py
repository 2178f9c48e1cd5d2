"""``python -m care_kb`` is the ``care-kb`` console script."""

import sys

from care_kb.cli.main import main

sys.exit(main())
