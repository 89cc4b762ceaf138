"""``python -m tools.browser``: run the browser test tier (see tools.browser.tier)."""
import sys

from tools.browser.tier import main

sys.exit(main())
