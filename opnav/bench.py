"""`python -m opnav.bench`: the benchmark of docs/performance.md (`opnav.experiments.bench`)."""

import sys

from opnav.experiments.bench import main

if __name__ == "__main__":
    sys.exit(main())
