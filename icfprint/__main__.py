"""``python -m icfprint``: the same command line as the ``icfprint`` script."""
import sys

from .cli import main

sys.exit(main())
