"""Outer loops of every mode against hand computations (Sections 3.5 and 4.2), and the first
ticks of each mode through the pure tick (acceleration-limited P step with explicit dt)."""

from __future__ import annotations

import math

import pytest

from controller.commands import Mode, SetMode, SetTargets
from controller.config import ControllerConfig, Gains, GapTargets
from controller.modes import (
    GapRate,
    HybridGate,
    ReleaseRun,
    gap_pd_speed_m_s,
    gap_speed_m_s,
    hybrid_speed_m_s,
    length_speed_m_s,
    model_target_gap_m,
    rov_speed_speed_m_s,
)
from controller.signals import FeederFeedback, FlexSample, SpeedSource, VehicleTelemetry
from controller.step import FeederController, TickInputs
from tests.doubles import SettableGap


class LinearModel:
    """Target gap 0.5 + 0.5 |v| (a stand-in with known values, not the paper's model)."""

    def target_gap_m(self, speed_m_s: float) -> float:
        return 0.5 + 0.5 * abs(speed_m_s)


class NanModel:
    def target_gap_m(self, speed_m_s: float) -> float:
        return math.nan


def test_gap_p_by_hand() -> None:
    # taut: gap 0.9 above target 0.7 -> pay out kp * 0.2
    assert gap_speed_m_s(0.9, 0.7, 3.0) == pytest.approx(0.6)
    # slack: gap below target -> haul in
    assert gap_speed_m_s(0.5, 0.7, 3.0) == pytest.approx(-0.6)
    # feed-forward adds a fraction of the ROV speed; ignored without a speed
    assert gap_speed_m_s(0.7, 0.7, 3.0, 0.5, 0.4) == pytest.approx(0.2)
    assert gap_speed_m_s(0.7, 0.7, 3.0, 0.5, None) == 0.0


def test_length_and_rov_speed_and_gap_pd_by_hand() -> None:
    assert length_speed_m_s(10.0, 12.0, 1.0) == pytest.approx(2.0)
    assert length_speed_m_s(12.5, 12.0, 2.0) == pytest.approx(-1.0)
    assert rov_speed_speed_m_s(0.3, 1.0) == pytest.approx(0.3)
    assert rov_speed_speed_m_s(-0.2, 0.8) == pytest.approx(-0.16)
    # 2 * (0.9 - 0.8) + 0.3 * 0.5 = 0.35
    assert gap_pd_speed_m_s(0.9, 0.8, 0.5, 2.0, 0.3) == pytest.approx(0.35)


def test_model_target_gap_bounds_and_fallback() -> None:
    m = LinearModel()
    assert model_target_gap_m(m, 0.4, 0.7, 0.2, 1.1) == (pytest.approx(0.7), True)
    assert model_target_gap_m(m, -0.4, 0.7, 0.2, 1.1)[0] == pytest.approx(0.7)
    assert model_target_gap_m(m, 2.0, 0.7, 0.2, 1.1) == (1.1, True)  # 1.5 clamped
    assert model_target_gap_m(m, None, 0.65, 0.2, 1.1) == (0.65, False)
    assert model_target_gap_m(m, math.nan, 0.65, 0.2, 1.1) == (0.65, False)
    assert model_target_gap_m(NanModel(), 0.3, 0.65, 0.2, 1.1) == (0.65, False)


def test_gap_rate_by_hand() -> None:
    r = GapRate()
    assert r.update(0.70, 0.0, 0.0) == 0.0  # first sample: no rate yet
    assert r.update(0.72, 0.04, 0.0) == pytest.approx(0.5)  # 0.02 m / 0.04 s, no filter
    r2 = GapRate()
    r2.update(0.70, 0.0, 0.1)
    alpha = 1.0 - math.exp(-0.4)
    assert r2.update(0.72, 0.04, 0.1) == pytest.approx(alpha * 0.5)
    r2.reset()
    assert r2.rate_m_s == 0.0
    assert r2.update(5.0, 1.0, 0.1) == 0.0  # no kick after a reset


def test_hybrid_gate_taut_margin_and_slack_time() -> None:
    g = HybridGate()
    assert not g.p_active(0.74, 0.70, 0.0, 0.05, 1.0)  # 4 cm above: dead band
    assert g.p_active(0.75 + 1e-9, 0.70, 0.0, 0.05, 1.0)  # 5 cm above: taut, active
    assert not g.p_active(0.60, 0.70, 1.00, 0.05, 1.0)  # below since t = 1.00
    assert not g.p_active(0.60, 0.70, 2.00, 0.05, 1.0)  # exactly 1 s: not "more than"
    assert g.p_active(0.60, 0.70, 2.04, 0.05, 1.0)  # more than 1 s below: slack, active
    assert not g.p_active(0.72, 0.70, 2.08, 0.05, 1.0)  # back above: dead band, timer reset
    assert not g.p_active(0.60, 0.70, 2.12, 0.05, 1.0)


def test_hybrid_speed_by_hand() -> None:
    # 1.0 * 0.3 + 0.3 * 0.1 + 2 * (0.8 - 0.7) = 0.53 with P, 0.33 without
    assert hybrid_speed_m_s(0.8, 0.7, 0.1, 0.3, True, 2.0, 0.3, 1.0) == pytest.approx(0.53)
    assert hybrid_speed_m_s(0.8, 0.7, 0.1, 0.3, False, 2.0, 0.3, 1.0) == pytest.approx(0.33)


def test_release_run_counts_whole_ticks() -> None:
    mpt = 2.0 * math.pi * 0.04 / 2048
    run = ReleaseRun(1000, 2.0, 0.3, mpt, Mode.GAP, auto=False)
    assert run.target_ticks == 1000 + round(2.0 / mpt) == 1000 + 16297
    assert run.remaining_m(1000, mpt) == pytest.approx(16297 * mpt)
    assert run.request_m_s(1000, mpt, 1.5, 1.5) == pytest.approx(0.3)  # cruise
    assert run.request_m_s(run.target_ticks + 100, mpt, 1.5, 1.5) < 0.0  # overshoot: back
    assert run.done(run.target_ticks + 1, 0.001, 0.005)
    assert not run.done(run.target_ticks + 2, 0.0, 0.005)
    assert not run.done(run.target_ticks, 0.01, 0.005)


# ----------------------------------------------------------------------------- tick level

# explicit gains for the hand computations: gap P 3 1/s, no reference shaping
CFG = ControllerConfig(gains=Gains(gap_kp_1_s=3.0), gap=GapTargets(target_tau_s=0.0))
DT = 0.04


def feedback(t: float, seq: int, ticks: int = 0, wheel_rad_s: float = 0.0) -> FeederFeedback:
    return FeederFeedback(t, seq, ticks, wheel_rad_s, 0.0, 0.5, 12.0)


def vehicle(
    t: float, seq: int, speed: float | None = 0.4, command: float | None = None
) -> VehicleTelemetry:
    return VehicleTelemetry(
        t, seq, speed, SpeedSource.MEASURED, 1.5, 0.0, speed_command_m_s=command
    )


def run_mode(
    mode: Mode,
    gap: float,
    ticks: int,
    speed: float | None = 0.4,
    command: float | None = None,
    extra: tuple[SetTargets, ...] = (),
) -> list[float]:
    """Target line speeds of the first ``ticks`` ticks (the first one applies the switch; the
    first tick's dt is 1 / loop_hz = 0.04 s) after switching to ``mode`` with the
    wheel at rest (the measured speed stays 0: only the outer loop and the limits act)."""
    c = FeederController(CFG, LinearModel(), SettableGap(gap))
    out = []
    for k in range(ticks):
        t = k * DT
        cmds = (SetMode(mode), *extra) if k == 0 else ()
        o = c.tick(
            TickInputs(
                t, feedback(t, k), FlexSample(t, k, 2000), vehicle(t, k, speed, command), cmds
            )
        )
        assert all(r.accepted for r in o.results), o.results
        out.append(o.status.target_line_speed_m_s)
    return out


def test_gap_mode_p_step_is_acceleration_limited_then_kp_times_error() -> None:
    # ROV at 0.4 m/s -> target 0.7 m; gap 0.8 -> request 3.0 * 0.1 = 0.3 m/s.
    # From rest the target rises by a dt = 1.5 * 0.04 = 0.06 m/s per tick: 0.06 ... 0.3.
    v = run_mode(Mode.GAP, 0.8, 8)
    assert v[:5] == pytest.approx([0.06, 0.12, 0.18, 0.24, 0.30])
    assert v[5:] == pytest.approx([0.3, 0.3, 0.3])


def test_gap_mode_without_vehicle_speed_uses_the_fallback_target() -> None:
    # no speed: fallback 0.7 m; gap 0.65 -> 3 * -0.05 = -0.15 m/s (haul-in)
    v = run_mode(Mode.GAP, 0.65, 4, speed=None)
    assert v == pytest.approx([-0.06, -0.12, -0.15, -0.15])


def test_gap_mode_with_the_rov_still_pays_out_only_beyond_the_deadband() -> None:
    # ROV still (0 m/s): target 0.5; gap 0.6 is 0.1 above: inside the 0.15 m deadband -> 0
    assert run_mode(Mode.GAP, 0.6, 3, speed=0.0) == pytest.approx([0.0, 0.0, 0.0])
    # gap 0.8: 0.3 above -> 3 * (0.3 - 0.15) = 0.45 (limited from rest by 0.06 per tick)
    assert run_mode(Mode.GAP, 0.8, 10, speed=0.0)[-1] == pytest.approx(0.45)
    # haul-in is not affected: gap 0.45 -> 3 * -0.05 = -0.15
    assert run_mode(Mode.GAP, 0.45, 6, speed=0.0)[-1] == pytest.approx(-0.15)
    # moving ROV (0.4 m/s, target 0.7): gap 0.8 -> 3 * 0.1 = 0.3, no deadband
    assert run_mode(Mode.GAP, 0.8, 8, speed=0.4)[-1] == pytest.approx(0.3)


def test_gap_target_reference_shaping_by_hand() -> None:
    cfg = ControllerConfig(gains=Gains(gap_kp_1_s=3.0), gap=GapTargets(target_tau_s=1.0))
    c = FeederController(cfg, LinearModel(), SettableGap(0.9))
    targets = []
    for k in range(4):
        t = k * DT
        o = c.tick(
            TickInputs(
                t,
                feedback(t, k),
                FlexSample(t, k, 2000),
                vehicle(t, k, 0.4),
                (SetMode(Mode.GAP),) if k == 0 else (),
            )
        )
        targets.append(o.status.target_gap_m)
    # starts from the measured gap 0.9, then moves to the model's 0.7 with alpha = 1 - e^-0.04
    a = 1.0 - math.exp(-0.04)
    f1 = 0.9 + a * (0.7 - 0.9)
    f2 = f1 + a * (0.7 - f1)
    f3 = f2 + a * (0.7 - f2)
    assert targets == pytest.approx([0.9, f1, f2, f3])


def test_gap_override_replaces_the_model_target() -> None:
    v = run_mode(Mode.GAP, 0.8, 3, extra=(SetTargets(gap_override_m=0.9),))
    assert v == pytest.approx([-0.06, -0.12, -0.18])  # 3 * (0.8 - 0.9) = -0.3, limited


def test_gap_pd_targets_a_fixed_08() -> None:
    # gap 0.9 constant: rate 0; 2.0 * (0.9 - 0.8) = 0.2
    v = run_mode(Mode.GAP_PD, 0.9, 5)
    assert v == pytest.approx([0.06, 0.12, 0.18, 0.2, 0.2])


def test_rov_speed_mode_delivers_the_speed_command() -> None:
    v = run_mode(Mode.ROV_SPEED, 0.1, 6, speed=0.1, command=0.25)  # command preferred
    assert v == pytest.approx([0.06, 0.12, 0.18, 0.24, 0.25, 0.25])


def test_hybrid_p_part_gated() -> None:
    # speed command 0.2 -> target 0.6; gap 0.63 (3 cm above: no P): 1.0 * 0.2 = 0.2
    v = run_mode(Mode.HYBRID, 0.63, 5, speed=0.2, command=0.2)
    assert v == pytest.approx([0.06, 0.12, 0.18, 0.2, 0.2])
    # gap 0.70 (10 cm above: P active): 0.2 + 2.0 * 0.1 = 0.4
    v = run_mode(Mode.HYBRID, 0.70, 8, speed=0.2, command=0.2)
    assert v[-1] == pytest.approx(0.4)
    # gap 0.55 (below): P only after more than 1 s -> 0.2 for 25 ticks, then 0.2 - 0.1 = 0.1
    v = run_mode(Mode.HYBRID, 0.55, 40, speed=0.2, command=0.2)
    assert v[20] == pytest.approx(0.2)
    assert v[-1] == pytest.approx(0.1)


def test_length_mode_steps_toward_the_target() -> None:
    c = FeederController(CFG, LinearModel(), SettableGap(0.7))
    out = []
    for k in range(12):
        t = k * DT
        cmds = (SetMode(Mode.LENGTH, target_length_m=10.25),) if k == 0 else ()
        o = c.tick(TickInputs(t, feedback(t, k), None, None, cmds))
        assert all(r.accepted for r in o.results)
        out.append(o.status.target_line_speed_m_s)
        assert o.status.target_length_m == 10.25
    # 1.0 * 0.25 = 0.25 requested; the 10 m start is far from the limits
    assert out == pytest.approx([0.06, 0.12, 0.18, 0.24] + [0.25] * 8)


@pytest.mark.parametrize(
    "mode", [Mode.HOLD, Mode.FIXED_NO_COMPLIANT, Mode.PASSIVE, Mode.PASSIVE_SLACK]
)
def test_fixed_length_modes_brake(mode: Mode) -> None:
    c = FeederController(CFG, LinearModel(), SettableGap(0.7), initial_mode=Mode.GAP)
    o = c.tick(
        TickInputs(
            0.0, feedback(0.0, 0), FlexSample(0.0, 0, 2000), vehicle(0.0, 0), (SetMode(mode),)
        )
    )
    assert o.feeder_command.brake and o.feeder_command.pwm == 0.0
    assert o.status.mode == mode


def test_passive_taut_is_unpowered() -> None:
    c = FeederController(CFG, LinearModel(), SettableGap(0.7))
    o = c.tick(TickInputs(0.0, feedback(0.0, 0), None, None, (SetMode(Mode.PASSIVE_TAUT),)))
    assert o.feeder_command.enable is False and o.feeder_command.brake is False
    assert o.feeder_command.pwm == 0.0
