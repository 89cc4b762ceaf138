"""``python -m tools.bench NAME [options]``: ``ladder bench`` without the rest of the command."""
import sys

from tools import cli

sys.exit(cli.main(["bench", *sys.argv[1:]]))
