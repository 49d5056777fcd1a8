"""`python -m bimanual.cli`."""

import sys

from bimanual.cli import main

sys.exit(main())
