"""`python -m armhil.m4`: see armhil.m4."""

import sys

from .launcher import main

sys.exit(main())
