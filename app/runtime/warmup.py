"""``python -m app.runtime.warmup``: compile the simulated plant's numba kernels into numba's
cache once, at install time (scripts/bootstrap.sh, the image build), so that the first
``tetherctl demo`` after an install starts as quickly as every later one (issue 18: 11.6 s on
an empty cache). Both demo plants are stepped, with and without the USV, so every kernel
signature the console uses is compiled. Prints the seconds it took."""

from __future__ import annotations

import sys

import numpy as np

from app.runtime.factory import demo_scenario, warm_up_plant
from hardware.sim.plant import Plant


def main() -> int:
    took_s = sum(
        warm_up_plant(Plant(demo_scenario(with_usv=usv), np.random.default_rng(0)))
        for usv in (False, True)
    )
    print(f"tetherctl: plant kernels compiled into numba's cache in {took_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
