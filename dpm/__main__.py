"""`python -m dpm <stage>`: the same as the `dpm` command."""

import sys

from dpm.cli import main

sys.exit(main())
