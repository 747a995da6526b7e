"""Benchmarks of the paper's case (not part of the test suite): the same as `vbi-jax bench`.

python benchmarks/run.py [--quick] [--json] [--batches 1,8,32,128] [--out vbi_out/bench.json]
"""

import sys

from vbi_jax.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
