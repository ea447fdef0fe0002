"""Plant benchmark (issue 3): real-time factor of the evaluation and stress cases, startup and
peak memory. Same as ``tetherctl bench plant``; run ``python benchmarks/plant_bench.py --json``
(``--quick``: 2 simulated s, best of 1, every case and both startups once; exit code 0 whatever
the figures).
"""

from __future__ import annotations

import argparse
import sys

from app.cli.bench import plant_add_arguments, plant_run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="plant_bench", description=__doc__)
    plant_add_arguments(parser)
    return plant_run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
