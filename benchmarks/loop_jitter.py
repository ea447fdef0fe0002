"""Loop period jitter in real time at 25 Hz and 100 Hz with the plant in the same process
(issue 4, Performance: p99 jitter < 2 ms at 100 Hz, no overruns in 10 min).

Baseline measured in the same run: a bare asyncio loop sleeping to the same absolute deadlines.
The logic lives in app/evaluation/bench_loop.py (``tetherctl bench loop``).

    .venv/bin/python benchmarks/loop_jitter.py [--duration 20] [--rates 25 100] [--spin 0]
    .venv/bin/python benchmarks/loop_jitter.py --duration 600 --rates 100   # the 10 min figure
    .venv/bin/python benchmarks/loop_jitter.py --quick   # 2 s per rate; exit code not judged
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.cli.bench import loop_add_arguments, loop_run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    loop_add_arguments(parser)
    return loop_run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
