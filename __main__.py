"""``python -m hair_preview …``: the command-line verbs."""
import sys

from .addon.cli import main

sys.exit(main(sys.argv[1:]))
