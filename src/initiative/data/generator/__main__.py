"""``python -m initiative.data.generator`` is ``initiative data generate``."""

import sys

from ...cli import main

sys.exit(main(["data", "generate", *sys.argv[1:]]))
