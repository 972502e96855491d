"""`python -m swarm_observer`."""

import sys

from .cli import main

sys.exit(main())
