"""``python -m riemann.bench``."""

from riemann.bench.cli import main

main()
