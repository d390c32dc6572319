"""Throughput of jaxime's evaluators on this machine, side by side with numpy and pycapacity.

The benchmark ships inside the package (``jaxime bench`` runs the same code from an installed
wheel); this script is the same command, for a source checkout:

    python experiments/benchmark.py                 # CPU, default sizes (a few minutes)
    python experiments/benchmark.py --quick         # seconds
    python experiments/benchmark.py --device gpu --json gpu.json
    python experiments/benchmark.py --sizes grid2=2048,sweep=1e9 --only ime2,sweep
"""

import sys

from jaxime.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
