"""The USV's waves (hardware/sim/usv.py WaveField): the spectrum integrates to (Hs/4)^2, the
sampled band holds nearly all of it, the elevation's variance over a record matches (Hs/4)^2,
the dispersion relation, and the seed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from controller.signals import UsvTarget
from hardware.sim.params import UsvParams, WaveParams
from hardware.sim.usv import UsvModel, WaveField, wave_number, wave_spectrum


def test_pierson_moskowitz_integrates_to_hs_over_4_squared_and_jonswap_nearly() -> None:
    """m0 = Hs^2/16 exactly for Pierson-Moskowitz; JONSWAP's A_gamma = 1 - 0.287 ln gamma is
    an approximation (DNV-RP-C205): within 2 %."""
    for spectrum, tol in (("pierson_moskowitz", 1e-6), ("jonswap", 0.02)):
        p = WaveParams(significant_height_m=1.2, peak_period_s=5.0, spectrum=spectrum)
        wp = 2 * math.pi / p.peak_period_s
        m0 = sum(
            quad(lambda w, p=p: float(wave_spectrum(np.array([w]), p)[0]), a, b, limit=200)[0]
            for a, b in ((0.05 * wp, wp), (wp, 3 * wp), (3 * wp, 100 * wp))
        )
        print(f"\n{spectrum}: m0 = {m0:.6f} m^2, (Hs/4)^2 = {(1.2 / 4) ** 2:.6f} m^2")
        assert m0 == pytest.approx((1.2 / 4) ** 2, rel=tol)


def test_the_sampled_band_holds_what_the_spectrum_puts_in_it() -> None:
    """Before scaling, sum a_i^2 / 2 estimates the spectrum's integral over the band
    [0.5, 3] w_p: for Pierson-Moskowitz that is exp(-5/4 / 3^4) - exp(-5/4 / 0.5^4) = 0.9847
    of (Hs/4)^2 (the CDF is exp(-5/4 (w/w_p)^-4)); the jittered bins estimate it to 3 %."""
    expected = math.exp(-1.25 / 3**4) - math.exp(-1.25 / 0.5**4)
    ratios = [
        WaveField(
            WaveParams(significant_height_m=1.0, spectrum="pierson_moskowitz", seed=s)
        ).band_variance_ratio
        for s in range(20)
    ]
    print(f"\nband ratio {np.mean(ratios):.4f} +- {np.std(ratios):.4f} (analytic {expected:.4f})")
    assert abs(np.mean(ratios) - expected) < 0.005
    assert max(abs(r - expected) for r in ratios) < 0.03


@pytest.mark.parametrize("spectrum", ["jonswap", "pierson_moskowitz"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_elevation_variance_over_an_hour_matches_hs_over_4_squared(
    spectrum: str, seed: int
) -> None:
    """At a fixed point, over 3600 s sampled at 10 Hz: the sample variance of the heave is
    (Hs/4)^2 within 2 % (measured: within 0.8 % for these six), the mean within 1 cm."""
    hs = 1.0
    field = WaveField(
        WaveParams(significant_height_m=hs, peak_period_s=4.0, spectrum=spectrum, seed=seed)  # type: ignore[arg-type]
    )
    assert field.variance_m2 == pytest.approx((hs / 4) ** 2, rel=1e-12)
    t = np.arange(0.0, 3600.0, 0.1)
    eta = np.array([field.at(3.0, -2.0, float(x))[0] for x in t])
    ratio = float(eta.var()) / (hs / 4) ** 2
    print(f"\n{spectrum} seed {seed}: var / (Hs/4)^2 = {ratio:.4f}, mean {eta.mean():.2e} m")
    assert abs(ratio - 1.0) < 0.02
    assert abs(float(eta.mean())) < 0.01


def test_a_holding_usv_heaves_with_the_waves_variance() -> None:
    """The vessel holds still (waves exert no horizontal force), so its heave is the
    elevation at one point: (Hs/4)^2 over 20 min at 50 Hz within 3 %."""
    waves = WaveParams(significant_height_m=0.6, peak_period_s=3.0, seed=5)
    m = UsvModel(UsvParams(waves=waves), (0.0, 0.0))
    m.command(UsvTarget(0.0, 0.0, hold=True))
    heave = []
    for _ in range(round(1200 / 0.02)):
        m.step(0.02, np.zeros(3), np.zeros(3))
        heave.append(m.heave_m)
    assert m.x_m == 0.0 and m.y_m == 0.0
    ratio = float(np.var(heave)) / (0.6 / 4) ** 2
    print(f"\nUSV heave var / (Hs/4)^2 = {ratio:.4f}")
    assert abs(ratio - 1.0) < 0.03


def test_wave_numbers_satisfy_the_dispersion_relation() -> None:
    w = np.linspace(0.5, 6.0, 12)
    np.testing.assert_allclose(wave_number(w, None), w**2 / 9.81, rtol=1e-15)
    for depth in (0.5, 3.0, 30.0):
        k = wave_number(w, depth)
        np.testing.assert_allclose(9.81 * k * np.tanh(k * depth), w**2, rtol=1e-12)
        assert np.all(k >= w**2 / 9.81)  # shallower water, shorter waves


def test_the_wave_seed_decides_the_sea_and_calm_is_exactly_zero() -> None:
    def series(seed: int) -> list[tuple[float, float, float]]:
        f = WaveField(WaveParams(significant_height_m=0.5, seed=seed))
        return [f.at(1.0, 2.0, 0.1 * k) for k in range(100)]

    assert series(4) == series(4)
    assert series(4) != series(5)
    calm = WaveField(WaveParams())
    assert calm.at(1.0, 2.0, 3.0) == (0.0, 0.0, 0.0) and calm.variance_m2 == 0.0


def test_over_many_seeds_the_sea_at_one_instant_has_the_same_variance() -> None:
    """Random phases: across 400 seeds the elevation at t = 0 has mean 0 and variance
    (Hs/4)^2 (sampling: the variance within 20 %, the mean within 4 sigma / sqrt(400))."""
    hs = 1.0
    eta = np.array(
        [
            WaveField(WaveParams(significant_height_m=hs, seed=s)).at(0.0, 0.0, 0.0)[0]
            for s in range(400)
        ]
    )
    print(
        f"\nensemble at t = 0: mean {eta.mean():.4f} m, "
        f"var / (Hs/4)^2 {eta.var() / (hs / 4) ** 2:.3f}"
    )
    assert abs(eta.mean()) < 4 * (hs / 4) / math.sqrt(400)
    assert abs(eta.var() / (hs / 4) ** 2 - 1.0) < 0.2
