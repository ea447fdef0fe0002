"""Two measurements in gap mode: the flex gap and the tension estimated from the motor current
(docs/control.md "Two measurements: flex and tension"; issue 14).

With ``gap.flex_grace_s`` set, a flex reading that goes stale or invalid no longer holds the
feeder at once: gap mode follows the ROV's speed, guarded by the tension estimate, for at most
the grace, with a GAP_DEGRADED warning; past it, or without a ROV speed or a tension
estimate, it holds exactly as without a grace. A flex trimmed at its high end lets the
tension estimate confirm "stretched" and pay out faster (``tension.payout_gain_m_s_n``).

The plant here is a wheel double on a V-system double (:class:`VWheel`): the motor of the
simulated feeder (``m dv/dt = F_stall (pwm - v / v_max) + T - T_1c sign v``, current
``F_motor R / k_t + i_0 sign v``), a gap that opens as the ROV takes more line than the feeder
pays out, and a line that turns stiff once the V is fully open (2 ell = 1.2 m)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import pytest

from controller.commands import AlarmCode, Mode, SetMode, Severity
from controller.config import ControllerConfig, GapTargets, TensionConfig
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    SpeedSource,
    VehicleTelemetry,
)
from controller.step import FeederController, TickInputs, TickOutput
from controller.targets import tension_extra_m_s
from tests.doubles import GapReadingStub

DT = 0.04
HOLD = FeederCommand.hold()
FLEX_END_M = 1.178  # the flex's calibrated high end (the demo rig's)
GRACE_S = 2.0
BASE = ControllerConfig(gap=GapTargets(target_tau_s=0.0))  # the model's target unshaped
GRACE = replace(BASE, gap=replace(BASE.gap, flex_grace_s=GRACE_S))


class ConstantModel:
    def __init__(self, gap_m: float = 0.8) -> None:
        self.gap_m = gap_m

    def target_gap_m(self, speed_m_s: float) -> float:
        del speed_m_s
        return self.gap_m


class VWheel:
    """The feeder's wheel on a V-system pulled by a ROV (module docstring). ``surplus_m``: line
    paid out beyond what the ROV took since the start; the gap is ``0.8 - surplus`` within
    [0.15, 1.2]; past 1.2 m the line stretches at 200 N/m on top of 0.1 N of drag. The ROV
    speeds up to ``rov_m_s`` at 0.3 m/s^2 unless the pull reaches its 30 N of thrust (then it
    stops). Free-wheeling,
    the line goes out at the ROV's pace against the gearbox's 2 N."""

    STIFF_N_M = 200.0
    DRAG_N = 0.1
    THRUST_N = 30.0
    BACKDRIVE_N = 2.0  # the unpowered gearbox
    ROV_ACCEL_M_S2 = 0.3  # the plant's ROV: 0.4 m/s in 1.3 s

    def __init__(self, cfg: ControllerConfig) -> None:
        f = cfg.feeder
        self.R, self.mpt, self.vmax = f.wheel_radius_m, f.metres_per_tick, f.max_line_speed_m_s
        self.stall_n, self.tau_s = 15.0, 0.08
        self.mass = self.tau_s * self.stall_n / self.vmax
        self.kt, self.i0, self.t1c = 0.12, 0.15, 0.03  # the plant's = TensionConfig's
        self.v = 0.0
        self.x = 5000.5 * self.mpt
        self.surplus_m = 0.0
        self.rov_m_s = 0.0
        self.rov_actual_m_s = 0.0
        self.cmd = HOLD
        self.seq = 0

    @property
    def open_gap_m(self) -> float:
        return 0.8 - self.surplus_m

    @property
    def gap_m(self) -> float:
        return min(max(self.open_gap_m, 0.15), 1.2)

    @property
    def tension_n(self) -> float:
        return self.DRAG_N + self.STIFF_N_M * max(self.open_gap_m - 1.2, 0.0)

    def motor_force_n(self) -> float:
        c = self.cmd
        if not c.enable or c.brake:
            return 0.0
        return self.stall_n * (c.pwm - self.v / self.vmax)

    def step(self, dt: float, n: int = 40) -> None:
        h = dt / n
        for _ in range(n):
            t = self.tension_n
            wanted = self.rov_m_s if t < self.THRUST_N else 0.0
            step = self.ROV_ACCEL_M_S2 * h
            self.rov_actual_m_s += min(max(wanted - self.rov_actual_m_s, -step), step)
            if self.cmd.brake:
                self.v = 0.0
            elif not self.cmd.enable:  # free-wheel: out at the ROV's pace against 2 N
                self.v = self.rov_actual_m_s
                self.surplus_m = max(self.surplus_m, -0.4 - self.BACKDRIVE_N / self.STIFF_N_M)
            else:
                sign = 1.0 if self.v > 1e-9 else -1.0 if self.v < -1e-9 else 0.0
                self.v += h * (self.motor_force_n() + t - self.t1c * sign) / self.mass
            self.x += self.v * h
            self.surplus_m += (self.v - self.rov_actual_m_s) * h

    def feedback(self, t: float) -> FeederFeedback:
        self.seq += 1
        c = self.cmd
        powered = c.enable and not c.brake
        sign = 1.0 if self.v > 1e-6 else -1.0 if self.v < -1e-6 else 0.0
        current = self.motor_force_n() * self.R / self.kt + self.i0 * sign if powered else 0.0
        return FeederFeedback(
            t,
            self.seq,
            math.floor(self.x / self.mpt),
            self.v / self.R,
            c.pwm if powered else 0.0,
            current,
            12.0,
            brake_engaged=c.brake,
        )


class TrimmedFlex:
    """The flex chain's answer: the double's gap, trimmed at the calibrated high end."""

    def __init__(self, wheel: VWheel) -> None:
        self.wheel = wheel
        self.valid = True

    def update(self, sample: FlexSample) -> GapReadingStub:
        del sample
        if not self.valid:
            return GapReadingStub(None, False, True, "sensor open circuit")
        g = self.wheel.gap_m
        return GapReadingStub(min(g, FLEX_END_M), True, g <= FLEX_END_M)


@dataclass
class Row:
    t: float
    out: TickOutput
    gap_m: float
    pull_n: float


class Run:
    """Controller + VWheel + flex, ticked at DT; ``flex_on`` False: no new flex sample (the
    runtime keeps passing the newest one); ``rov_speed_known`` False: telemetry without speed."""

    def __init__(self, cfg: ControllerConfig, target_gap_m: float = 0.8) -> None:
        self.wheel = VWheel(cfg)
        self.flex = TrimmedFlex(self.wheel)
        self.c = FeederController(cfg, ConstantModel(target_gap_m), self.flex)
        self.k = 0
        self.flex_on = True
        self.rov_speed_known = True
        self.reported_m_s: float | None = None  # set: the telemetry's speed, whatever the ROV does
        self.last_flex = FlexSample(0.0, 0, 2000)
        self.rows: list[Row] = []
        self.tick(SetMode(Mode.GAP))
        assert self.rows[-1].out.results[0].accepted, self.rows[-1].out.results

    def tick(self, *commands: SetMode) -> TickOutput:
        t = self.k * DT
        if self.flex_on:
            self.last_flex = FlexSample(t, self.k, 2000)
        w = self.wheel
        # the ROV's speed through the water is not the line's range rate: 10 % high here
        speed = 1.1 * w.rov_actual_m_s if self.rov_speed_known else None
        if self.reported_m_s is not None:
            speed = self.reported_m_s
        out = self.c.tick(
            TickInputs(
                t,
                w.feedback(t),
                self.last_flex,
                VehicleTelemetry(t, self.k, speed, SpeedSource.MEASURED, 1.5, 0.0),
                commands,
            )
        )
        w.cmd = out.feeder_command
        w.step(DT)
        self.k += 1
        self.rows.append(Row(t, out, w.gap_m, w.tension_n))
        return out

    def run_s(self, seconds: float) -> list[Row]:
        start = len(self.rows)
        for _ in range(round(seconds / DT)):
            self.tick()
        return self.rows[start:]


def codes(out: TickOutput) -> dict[AlarmCode, Severity]:
    return {a.code: a.severity for a in out.status.alarms}


def tracking(cfg: ControllerConfig, rov_m_s: float = 0.25) -> Run:
    """Gap mode with the ROV going away at ``rov_m_s`` for 10 s: the gap loop settled."""
    r = Run(cfg)
    r.wheel.rov_m_s = rov_m_s
    rows = r.run_s(10.0)
    assert not any(row.out.status.failsafe for row in rows)
    assert abs(rows[-1].gap_m - 0.8 - rov_m_s / cfg.gains.gap_kp_1_s) < 0.05
    return r


def dropout(cfg: ControllerConfig, seconds: float) -> tuple[Run, list[Row]]:
    r = tracking(cfg)
    r.flex_on = False
    rows = r.run_s(seconds)
    r.flex_on = True
    return r, rows


def stale(rows: list[Row], run: Run, age_s: float) -> list[Row]:
    return [row for row in rows if row.t - run.last_flex.t_s > age_s + 1e-9]


# ---------------------------------------------------------------------------- the dropout


def test_a_2_s_flex_dropout_no_longer_holds_the_feeder() -> None:
    """Before (no grace): held from the first stale tick, the ROV pulls the braked line. Now:
    gap mode follows the ROV's speed through the dropout, a GAP_DEGRADED warning says so,
    the gap stays within 0.1 m of where it was (the ROV's reported speed is 10 % high) and
    the pull stays at the line's drag."""
    max_age = BASE.staleness.flex_max_age_s
    held_run, held = dropout(BASE, 2.0)
    grace_run, grace = dropout(GRACE, 2.0)
    gap0 = grace[0].gap_m
    # today: the first tick past the age holds, and the V stretches against the brake
    held_stale = stale(held, held_run, max_age)
    assert held_stale and all(row.out.feeder_command == HOLD for row in held_stale)
    assert all(codes(row.out).get(AlarmCode.FLEX_STALE) == Severity.CRITICAL for row in held_stale)
    # with the grace: never held, powered, a warning (not critical), healthy
    grace_stale = stale(grace, grace_run, max_age)
    assert len(grace_stale) == len(held_stale)
    for row in grace_stale:
        o = row.out
        assert not o.status.failsafe and o.feeder_command.enable and not o.feeder_command.brake
        assert codes(o) == {AlarmCode.GAP_DEGRADED: Severity.WARNING}
        assert o.tether_status.healthy and o.status.mode == Mode.GAP
    message = grace_stale[-1].out.status.alarms[0].message
    assert "follows the ROV's speed (+0.28 m/s)" in message
    gap_dev = max(abs(row.gap_m - gap0) for row in grace)
    pull_grace = max(row.pull_n for row in grace)
    pull_held = max(row.pull_n for row in held)
    gap_held = max(abs(row.gap_m - gap0) for row in held)
    print(
        f"\n2 s flex dropout at 0.25 m/s: held: gap moved {gap_held:.3f} m, pull {pull_held:.2f} N"
        f"; on the grace: gap moved {gap_dev:.3f} m, pull {pull_grace:.2f} N"
    )
    assert 0.01 < gap_dev <= 0.1  # the feed-forward's 10 % error for 1.5 s: 0.04 m
    assert pull_grace <= VWheel.DRAG_N + 0.05 < 5.0 < pull_held
    # the flex returns: gap control, no alarm
    after = grace_run.run_s(1.0)
    assert AlarmCode.GAP_DEGRADED not in codes(after[-1].out)
    assert not after[-1].out.status.failsafe and abs(after[-1].gap_m - gap0) < 0.05


def test_a_dropout_longer_than_the_grace_holds_exactly_as_today() -> None:
    """5 s without flex: on the grace from the first stale tick for GRACE_S, then held as
    without a grace (brake, PWM 0, FLEX_STALE critical, failsafe, unhealthy) until the flex
    returns; then gap control from rest."""
    max_age = GRACE.staleness.flex_max_age_s
    run, rows = dropout(GRACE, 5.0)
    late = stale(rows, run, max_age)
    on_grace = [row for row in late if not row.out.status.failsafe]
    held = [row for row in late if row.out.status.failsafe]
    assert late[: len(on_grace)] == on_grace  # the grace first, then held to the end
    assert len(on_grace) * DT == pytest.approx(GRACE_S, abs=1e-6)
    assert held[0].t - run.last_flex.t_s == pytest.approx(max_age + GRACE_S + DT, abs=DT)
    for row in held:
        o = row.out
        assert o.feeder_command == HOLD and not o.tether_status.healthy
        assert codes(o) == {AlarmCode.FLEX_STALE: Severity.CRITICAL}
    message = held[-1].out.status.alarms[0].message
    assert message.startswith("Feeder held (gap mode needs the gap): the newest flex sample is ")
    assert message.endswith(f"; no grace: its {GRACE_S:.2f} s grace is spent.")
    back = run.run_s(0.2)[0].out
    assert not back.status.failsafe and not back.feeder_command.brake
    assert AlarmCode.FLEX_STALE not in codes(back)


def test_without_a_grace_the_alarm_is_todays() -> None:
    run, rows = dropout(BASE, 1.0)
    o = stale(rows, run, BASE.staleness.flex_max_age_s)[-1].out
    assert o.status.alarms[0].message == (
        "Feeder held (gap mode needs the gap): the newest flex sample is 1.00 s old (limit 0.50 s)."
    )


@pytest.mark.parametrize(
    "change",
    [
        {"tension": TensionConfig(enabled=False)},  # no tension estimate
        {"rov": None},  # no ROV speed to follow
    ],
    ids=["no tension estimate", "no ROV speed"],
)
def test_without_the_other_measurements_it_holds_at_once(change: dict[str, object]) -> None:
    cfg = GRACE
    if "tension" in change:
        cfg = replace(GRACE, tension=change["tension"])  # type: ignore[arg-type]
    run = tracking(cfg)
    run.rov_speed_known = "rov" not in change
    run.flex_on = False
    rows = run.run_s(1.5)
    late = stale(rows, run, cfg.staleness.flex_max_age_s)
    first = late[0].out
    assert all(row.out.feeder_command == HOLD and row.out.status.failsafe for row in late)
    assert codes(first)[AlarmCode.FLEX_STALE] == Severity.CRITICAL
    why = "no tension estimate" if "tension" in change else "no ROV speed"
    [alarm] = [a for a in first.status.alarms if a.code == AlarmCode.FLEX_STALE]
    assert f"; no grace: {why}" in alarm.message


def test_a_braked_motor_gives_no_tension_estimate_so_it_holds_at_once() -> None:
    """The ROV at rest: gap mode's feeder braked (nothing to pay out): a flex dropout holds at
    once, the current of a braked motor says nothing of the line."""
    run = Run(GRACE)
    run.run_s(3.0)
    assert run.rows[-1].out.feeder_command.brake
    run.flex_on = False
    late = stale(run.run_s(1.0), run, GRACE.staleness.flex_max_age_s)
    assert all(row.out.feeder_command == HOLD for row in late)
    assert "no tension estimate to guard it (the motor is not powered)" in (
        late[0].out.status.alarms[0].message
    )


def test_an_invalid_flex_reading_runs_on_the_grace_too() -> None:
    run = tracking(GRACE)
    run.flex.valid = False
    o = run.run_s(1.0)[-1].out
    assert not o.status.failsafe and o.feeder_command.enable
    [alarm] = o.status.alarms
    assert alarm.code == AlarmCode.GAP_DEGRADED and alarm.severity == Severity.WARNING
    assert "the flex reading is invalid (sensor open circuit)" in alarm.message
    run.flex.valid = True
    o = run.run_s(0.2)[-1].out
    assert not o.status.alarms and not o.status.failsafe


def test_the_grace_is_a_budget_earned_back_while_the_gap_is_usable() -> None:
    """A dropout spends 1.52 s (38 stale ticks); 0.5 s of flex, and the 0.48 s of the next
    dropout before its sample is stale (a fresh reading is usable), earn 0.98 s back: the
    next dropout runs 2 - 1.52 + 0.98 = 1.46 s on the grace (36 ticks), not 2 s."""
    max_age = GRACE.staleness.flex_max_age_s
    run, _ = dropout(GRACE, 2.0)
    run.run_s(0.5)
    run.flex_on = False
    late = stale(run.run_s(3.0), run, max_age)
    on_grace = [row for row in late if not row.out.status.failsafe]
    assert len(on_grace) == 36


def test_a_dragged_line_on_the_grace_free_wheels_not_brakes() -> None:
    """The ROV drags the line (limits.drag_*) while the flex is out and its telemetry still
    says 0.25 m/s: the feeder yields (free-wheel, LINE_DRAGGED) instead of braking for want
    of a tension estimate, until the grace is spent (the tension guard off: it would pay
    out fast enough to avoid the drag)."""
    cfg = replace(GRACE, tension=replace(GRACE.tension, payout_gain_m_s_n=0.0))
    run = tracking(cfg)
    run.flex_on = False
    run.run_s(0.6)
    run.reported_m_s = 0.25
    run.wheel.ROV_ACCEL_M_S2 = 10.0  # a sudden take-off
    run.wheel.rov_m_s = 0.8
    rows = run.run_s(1.6)
    free = [row for row in rows if not row.out.feeder_command.enable]
    assert free, "never yielded"
    assert all(not row.out.feeder_command.brake for row in rows)
    assert AlarmCode.LINE_DRAGGED in codes(free[-1].out)
    assert AlarmCode.GAP_DEGRADED in codes(free[-1].out)
    assert not free[-1].out.status.failsafe


# ---------------------------------------------------------------------------- saturated high


def saturated(gain_m_s_n: float) -> list[Row]:
    """The ROV at 0.5 m/s, the target 1.08 m (the model's at 0.5 m/s): the trimmed flex shows
    at most 1.178 - 1.08 m of error, so the gap loop asks 0.29 m/s at kp 3 and the V opens."""
    cfg = replace(BASE, tension=replace(BASE.tension, payout_gain_m_s_n=gain_m_s_n))
    run = Run(cfg, target_gap_m=1.08)
    run.wheel.rov_m_s = 0.5
    return run.run_s(15.0)


def test_a_trimmed_flex_confirmed_stretched_by_the_tension_pays_out_faster() -> None:
    """Without the guard the motor hauls against the stretched V until the drag detector
    free-wheels it (LINE_DRAGGED critical); with it, the tension estimate above 1 N adds
    0.2 m/s per newton: the line keeps up with the ROV, powered, at about 2 N of pull."""
    off, on = saturated(0.0), saturated(0.2)
    pull_off, pull_on = max(r.pull_n for r in off), max(r.pull_n for r in on)
    late_on = on[-int(5.0 / DT) :]
    print(
        f"\nROV 0.5 m/s, flex trimmed at {FLEX_END_M} m: pull peak {pull_off:.2f} N without the "
        f"tension guard, {pull_on:.2f} N with it (last 5 s: {min(r.pull_n for r in late_on):.2f}"
        f"-{max(r.pull_n for r in late_on):.2f} N)"
    )
    assert any(AlarmCode.LINE_DRAGGED in codes(r.out) for r in off)
    assert not any(AlarmCode.LINE_DRAGGED in codes(r.out) for r in on)
    assert all(r.out.feeder_command.enable and not r.out.feeder_command.brake for r in on[50:])
    assert pull_on < 0.5 * pull_off
    assert all(1.0 < r.pull_n < 3.0 for r in late_on)  # stretched_n + (0.5 - 0.29) / 0.2
    [alarm] = late_on[-1].out.status.alarms
    assert alarm.code == AlarmCode.GAP_OUT_OF_RANGE and alarm.severity == Severity.WARNING
    assert "says the V-system is stretched: the feeder pays out 0." in alarm.message


def test_the_tension_guard_is_bounded() -> None:
    cfg = replace(BASE, tension=replace(BASE.tension, payout_gain_m_s_n=1.0, max_extra_m_s=0.1))
    assert tension_extra_m_s(None, cfg) == 0.0
    assert tension_extra_m_s(0.99, cfg) == 0.0
    assert tension_extra_m_s(1.05, cfg) == pytest.approx(0.05)
    assert tension_extra_m_s(50.0, cfg) == pytest.approx(0.1)
