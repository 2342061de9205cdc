"""`python -m sim_validate.cli`: the command line."""

import sys

from sim_validate.cli.main import main

sys.exit(main())
