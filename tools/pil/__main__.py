"""``python -m tools.pil``: run the processor-in-the-loop test tier (see tools.pil.tier)."""
import sys

from tools.pil.tier import main

sys.exit(main())
