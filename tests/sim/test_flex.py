"""The simulated flex sensor (hardware.sim.flex) against the data sheet and hand computations,
and end to end with the controller's chain: the ~120 ms delay of Section 3.3 and the 2 cm
calibration requirement over 0.2 .. 1.2 m (symmetric V geometry, no plant)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.sensing import (
    FlexChain,
    FlexReading,
    default_flex_calibration,
    fit_flex_calibration,
    plant_flex_calibration,
)
from controller.signals import FlexSample
from hardware.sim.flex import (
    FlexSensorModel,
    bend_for_gap_rad,
    derive_default_calibration,
    gap_for_bend_m,
)
from hardware.sim.params import FlexSensorParams

ELL_M = 0.6


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---------------------------------------------------------------- parameters and data sheet


def test_defaults_follow_the_data_sheet_and_table_2() -> None:
    p = FlexSensorParams()
    assert p.length_m == 0.110  # Table 2
    assert p.adc_max == 4095 and p.sample_rate_hz == 50.0
    assert p.resistance_ohm(0.0) == 10_000.0
    assert p.resistance_ohm(math.pi) == pytest.approx(20_000.0, rel=1e-12)  # 2x at 180 deg


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("flat_resistance_ohm", math.nan),
        ("flat_resistance_ohm", -1.0),
        ("noise_std_ohm", -0.1),
        ("adc_bits", 30),
        ("adc_bits", 12.0),
        ("sample_rate_hz", 0.0),
        ("transport_delay_s", math.inf),
        ("gain_quadratic_ohm_per_rad2", -1000.0),  # resistance would fall before pi
    ],
)
def test_params_are_bounded(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        FlexSensorParams(**{field: value})  # type: ignore[arg-type]


def test_counts_of_the_divider_by_hand() -> None:
    p = FlexSensorParams()
    assert p.counts(10_000.0) == 2048  # 4095 / 2 = 2047.5 -> 2048
    assert p.counts(20_000.0) == 2730  # 4095 * 2 / 3
    assert p.counts(5_000.0) == 1365  # 4095 / 3
    assert p.counts(0.0) == 0 and p.counts(1e12) == 4095


def test_bend_for_gap_geometry() -> None:
    assert bend_for_gap_rad(1.2, ELL_M) == pytest.approx(0.0, abs=1e-12)  # stretched
    assert bend_for_gap_rad(0.6, ELL_M) == pytest.approx(2.0 * math.pi / 3.0, rel=1e-12)
    assert bend_for_gap_rad(0.0, ELL_M) == pytest.approx(math.pi, rel=1e-12)
    assert gap_for_bend_m(2.0 * math.pi / 3.0, ELL_M) == pytest.approx(0.6, rel=1e-12)
    with pytest.raises(ValueError, match="gap_m"):
        bend_for_gap_rad(1.25, ELL_M)
    with pytest.raises(ValueError, match="arm_length_m"):
        bend_for_gap_rad(0.5, 0.0)


# ---------------------------------------------------------------- sampling and delay


def test_samples_at_the_sensor_rate_stamped_with_the_delay() -> None:
    m = FlexSensorModel(FlexSensorParams(noise_std_ohm=0.0), rng())
    m.update(0.0, 1.0)
    assert m.sample() is None  # taken at 0, not delivered before 40 ms
    m.update(0.039, 1.0)
    assert m.sample() is None
    m.update(0.040, 1.0)
    s = m.sample()
    assert s is not None and s.seq == 0 and s.t_s == pytest.approx(0.040)
    seen: list[FlexSample] = []
    for i in range(1, 1001):  # 1 ms plant steps for 1 s
        m.update(0.040 + i * 0.001, 1.0)
        smp = m.sample()
        assert smp is not None
        if not seen or smp.seq != seen[-1].seq:
            seen.append(smp)
    # delivered by t = 1.04 s: samples taken at k / 50 for k = 0 .. 50
    assert [x.seq for x in seen] == list(range(0, 51))
    for x in seen:
        assert (x.t_s - 0.040) * 50.0 == pytest.approx(x.seq, abs=1e-9)
        assert x.counts == FlexSensorParams().counts(10_000.0 + 10_000.0 / math.pi)


def test_large_plant_steps_interpolate_the_bend() -> None:
    p = FlexSensorParams(noise_std_ohm=0.0, adc_bits=24)
    m = FlexSensorModel(p, rng())
    samples = {}
    for i in range(11):  # 0.1 s plant steps, bend ramp 0.2 rad/s
        t = 0.1 * i
        m.update(t, 0.2 * t)
        s = m.sample()
        if s is not None:
            samples[s.seq] = s
    assert len(m._pending) == 2  # taken at 0.98 s and 1.0 s, not yet delivered
    for seq, s in samples.items():
        taken = seq / 50.0
        assert s.counts == p.counts(p.resistance_ohm(0.2 * taken))


def test_noise_std_and_drift() -> None:
    p = FlexSensorParams(noise_std_ohm=10.0, adc_bits=24, drift_ohm_per_s=0.0)
    m = FlexSensorModel(p, rng(3))
    chain_cfg = p.chain_config()
    values = []
    for i in range(5000):
        m.update(i * 0.02, 1.0)
        s = m.sample()
        if s is not None:
            r = chain_cfg.divider_resistance_ohm * s.counts / (p.adc_max - s.counts)
            values.append(r)
    assert np.std(values) == pytest.approx(10.0, rel=0.05)
    assert np.mean(values) == pytest.approx(p.resistance_ohm(1.0), abs=1.0)
    d = FlexSensorParams(noise_std_ohm=0.0, adc_bits=24, drift_ohm_per_s=2.0)
    m = FlexSensorModel(d, rng())
    m.update(0.0, 0.0)
    m.update(100.04, 0.0)
    s = m.sample()
    assert s is not None
    r = d.divider_resistance_ohm * s.counts / (d.adc_max - s.counts)
    assert r == pytest.approx(10_000.0 + 2.0 * 100.0, abs=0.01)  # taken at 100 s


def test_determinism_and_bad_inputs() -> None:
    def run(seed: int) -> list[int]:
        m = FlexSensorModel(FlexSensorParams(), rng(seed))
        out = []
        for i in range(300):
            m.update(i * 0.007, 1.5 + 0.3 * math.sin(i * 0.01))
            s = m.sample()
            out.append(-1 if s is None else s.counts)
        return out

    assert run(5) == run(5)
    assert run(5) != run(6)
    m = FlexSensorModel(FlexSensorParams(), rng())
    m.update(1.0, 0.5)
    with pytest.raises(ValueError, match="backwards"):
        m.update(0.5, 0.5)
    with pytest.raises(ValueError, match="bend_rad"):
        m.update(1.1, math.nan)
    with pytest.raises(ValueError, match="bend_rad"):
        m.update(1.1, -0.1)
    with pytest.raises(ValueError, match="bend_rad"):
        m.update(1.1, 3.2)


def _ramp_lags(read_every: int, adc_bits: int) -> list[float]:
    """Chain lag behind the true resistance on a bend ramp, measured at each new sample's
    stamp (host time): (R_true(t_stamp) - filtered) / dR/dt. Plant steps of 5 ms."""
    p = FlexSensorParams(noise_std_ohm=0.0, adc_bits=adc_bits)
    m = FlexSensorModel(p, rng())
    chain = FlexChain(p.chain_config())
    slope_rad_s = 0.5
    lags = []
    last_seq = -1
    for i in range(800):
        t = i * 0.005
        m.update(t, 0.3 + slope_rad_s * t)
        if i % read_every:
            continue  # the control tick reads only every read_every plant steps
        s = m.sample()
        if s is None or s.seq == last_seq:
            continue
        last_seq = s.seq
        r = chain.update(s)
        if t > 1.0:
            assert r.filtered_resistance_ohm is not None
            true_r = p.resistance_ohm(0.3 + slope_rad_s * s.t_s)
            lags.append((true_r - r.filtered_resistance_ohm) / (p.gain_ohm_per_rad * slope_rad_s))
    return lags


@pytest.mark.parametrize(
    ("read_every", "label"), [(4, "50 Hz: every sample"), (8, "25 Hz control tick")]
)
def test_total_delay_is_120_ms(read_every: int, label: str) -> None:
    fine = _ramp_lags(read_every, adc_bits=24)
    assert np.mean(fine) == pytest.approx(0.120, abs=1e-4), label
    assert np.max(np.abs(np.array(fine) - 0.120)) < 1e-3, label
    coarse = _ramp_lags(read_every, adc_bits=12)  # the default ADC: quantisation averages out
    assert np.mean(coarse) == pytest.approx(0.120, abs=0.003), label


# ---------------------------------------------------------------- calibration requirement


def _settled_readings(
    model: FlexSensorModel, chain: FlexChain, bend_rad: float, hold_s: float, dt_s: float = 0.01
) -> list[FlexReading]:
    """Hold a bend for hold_s, feeding every new sample to the chain; the readings of the
    second half of the hold (filter settled)."""
    t0 = model.t_s if model.t_s is not None else 0.0
    out: list[FlexReading] = []
    last_seq = -1
    n = round(hold_s / dt_s)
    for i in range(1, n + 1):
        model.update(t0 + i * dt_s, bend_rad)
        s = model.sample()
        if s is None or s.seq == last_seq:
            continue
        last_seq = s.seq
        r = chain.update(s)
        if i > n // 2:
            out.append(r)
    return out


def _calibrate_from_model(params: FlexSensorParams, seed: int) -> tuple[list[float], list[float]]:
    model = FlexSensorModel(params, rng(seed))
    chain = FlexChain(params.chain_config())
    model.update(0.0, bend_for_gap_rad(1.2, ELL_M))
    signals, gaps = [], []
    for g in np.linspace(0.2, 1.2, 11):
        readings = _settled_readings(model, chain, bend_for_gap_rad(float(g), ELL_M), 1.5)
        centred = [r.signal_ohm for r in readings if r.signal_ohm is not None]
        signals.append(float(np.mean(centred)))
        gaps.append(float(g))
    return signals, gaps


def _worst_error_m(params: FlexSensorParams, chain: FlexChain, seed: int) -> float:
    model = FlexSensorModel(params, rng(seed))
    gaps = np.random.default_rng(seed + 100).uniform(0.2, 1.2, 30)
    gaps = np.concatenate([[0.2, 1.2], gaps])
    model.update(0.0, bend_for_gap_rad(float(gaps[0]), ELL_M))
    worst = 0.0
    for g in gaps:
        for r in _settled_readings(model, chain, bend_for_gap_rad(float(g), ELL_M), 1.0):
            assert r.valid and r.gap_m is not None
            worst = max(worst, abs(r.gap_m - float(g)))
    return worst


@pytest.mark.parametrize(
    "params",
    [
        FlexSensorParams(),  # the data sheet's linear part, 10 ohm noise
        FlexSensorParams(  # a nonlinear, off-nominal part (flat 12.5 k, softer gain)
            flat_resistance_ohm=12_500.0,
            gain_ohm_per_rad=2_500.0,
            gain_quadratic_ohm_per_rad2=600.0,
            noise_std_ohm=20.0,
        ),
    ],
    ids=["nominal", "nonlinear"],
)
def test_calibration_from_model_data_recovers_the_gap_within_2_cm(
    params: FlexSensorParams,
) -> None:
    signals, gaps = _calibrate_from_model(params, seed=11)
    cal = fit_flex_calibration(signals, gaps)
    assert cal.rms_residual_m < 0.005
    worst = _worst_error_m(params, FlexChain(params.chain_config(cal)), seed=12)
    assert worst < 0.02


def test_default_calibration_meets_2_cm_on_the_default_sensor() -> None:
    p = FlexSensorParams()
    worst = _worst_error_m(p, FlexChain(p.chain_config(default_flex_calibration())), seed=21)
    assert worst < 0.02
    assert worst < 0.008  # what it actually achieves (model error 3.3 mm + noise)


def test_default_calibration_is_the_documented_fit() -> None:
    derived = derive_default_calibration()
    stored = default_flex_calibration()
    for got, want in zip(stored.coefficients, derived.coefficients, strict=True):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-18)
    assert stored.signal_max_ohm == pytest.approx(derived.signal_max_ohm, rel=1e-12)
    assert stored.max_residual_m == pytest.approx(derived.max_residual_m, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=0.2, max_value=1.2))
def test_noise_free_chain_inverts_the_geometry(gap_m: float) -> None:
    p = FlexSensorParams(noise_std_ohm=0.0)
    model = FlexSensorModel(p, rng())
    chain = FlexChain(p.chain_config(default_flex_calibration()))
    model.update(0.0, bend_for_gap_rad(gap_m, ELL_M))
    readings = _settled_readings(model, chain, bend_for_gap_rad(gap_m, ELL_M), 0.3)
    assert readings[-1].gap_m == pytest.approx(gap_m, abs=0.006)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(min_value=1e-4, max_value=0.3), min_size=1, max_size=60))
def test_delivered_sample_is_the_newest_due_for_any_plant_steps(steps_s: list[float]) -> None:
    p = FlexSensorParams()
    m = FlexSensorModel(p, rng())
    t = 0.0
    m.update(t, 1.0)
    for dt in steps_s:
        t += dt
        m.update(t, 1.0)
        s = m.sample()
        # samples are taken at k / 50 s and delivered 40 ms later: the newest delivered one
        newest_k = math.floor((t - p.transport_delay_s) * p.sample_rate_hz) + 1
        while newest_k >= 0 and newest_k / 50.0 + 0.040 > t + 1e-12:
            newest_k -= 1
        if newest_k < 0:
            assert s is None
        else:
            assert s is not None
            assert s.seq == newest_k
            assert s.t_s == pytest.approx(newest_k / 50.0 + 0.040, abs=1e-12)
            assert s.t_s <= t + 1e-12


def test_chain_config_carries_the_plant_calibration_over_to_another_sensor() -> None:
    base = plant_flex_calibration()
    assert FlexSensorParams().chain_config().calibration == base
    # a linear part with a softer gain: the same cubic in the bend, so c_i scale by (k0/k)^i
    k0 = 10_000.0 / math.pi
    soft = FlexSensorParams(flat_resistance_ohm=12_000.0, gain_ohm_per_rad=2_000.0)
    cfg = soft.chain_config()
    assert cfg.reference_resistance_ohm == 12_000.0
    ratio = k0 / 2_000.0
    for i, (got, want) in enumerate(
        zip(cfg.calibration.coefficients, base.coefficients, strict=True)
    ):
        assert got == pytest.approx(want * ratio**i, rel=1e-6, abs=1e-12)
    assert cfg.calibration.signal_max_ohm == pytest.approx(base.signal_max_ohm / ratio)
    # a non-linear part: the same gap at the same bend, up to the refit's own cubic error
    # (4.4 mm at the stretched end), which is added to the stored max residual
    bent = FlexSensorParams(gain_quadratic_ohm_per_rad2=500.0)
    cal = bent.chain_config().calibration
    assert 0.0 < cal.max_residual_m - base.max_residual_m < 0.006
    for b in np.linspace(base.signal_min_ohm / k0, base.signal_max_ohm / k0, 25):
        signal = bent.resistance_ohm(float(b)) - bent.flat_resistance_ohm
        assert cal.gap_m(signal) == pytest.approx(base.gap_m(k0 * float(b)), abs=0.006)
