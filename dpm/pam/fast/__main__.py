"""`python -m dpm.pam.fast`: build the native kernels now (make install runs it)."""

import sys

from dpm.pam.fast.kernels import main

sys.exit(main())
