"""``python -m riemann``: the same as the ``riemann`` command (:mod:`riemann.cli`)."""

import sys

from riemann.cli import main

sys.exit(main())
