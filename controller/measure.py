"""Phase 1 of the tick: what this tick knows of the world (:class:`Measurements`).

Two owners keep what must outlive one tick: :class:`FeederMonitor` judges each new feeder
sample (implausible feedback latched until the next plausible one, the encoder stall, the
deployed length through :class:`~controller.length.LengthTracker`), :class:`GapTracker` runs
the flex chain of Section 4.1 on each *new* flex sample and keeps its last reading and the
gap's derivative. :func:`measurements` then assembles the frozen record every later phase
reads: the input ages and verdicts (controller.safety), the line speed, the gap, the ROV's
speed, the tension estimated from the motor current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from controller.config import ControllerConfig
from controller.feeder import line_speed_m_s, tension_estimate_n
from controller.length import CarriedLength, LengthTracker
from controller.modes import GapRate
from controller.safety import (
    EncoderStallDetector,
    InputVerdict,
    encoder_jump,
    feedback_implausibility,
    feedback_numbers_ok,
    feedback_problem,
    is_fresh,
    sample_age_s,
)
from controller.signals import (
    FeederFeedback,
    FlexSample,
    SpeedSource,
    UsvTelemetry,
    VehicleTelemetry,
)
from controller.usv import UsvFollower, closing_speed_m_s

__all__ = [
    "FeederMonitor",
    "FeederObservation",
    "GapReading",
    "GapSensor",
    "GapTracker",
    "Measurements",
    "finite_or_none",
    "measurements",
]


def finite_or_none(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


class GapReading(Protocol):
    """What the tick reads from the flex chain's answer to one sample
    (controller.sensing.FlexReading implements it)."""

    @property
    def gap_m(self) -> float | None:
        """The gap; used only when ``valid`` (non-finite counts as unknown)."""

    @property
    def valid(self) -> bool:
        """False: no usable gap from this sample (``reason`` says why)."""

    @property
    def in_range(self) -> bool:
        """False: the signal was trimmed to the calibrated range (gap at the range's end)."""

    @property
    def reason(self) -> str:
        """Why the reading is invalid ('' when valid)."""

    @property
    def signal_ohm(self) -> float | None:
        """The centred, filtered signal fed to the cubic (shown, recorded)."""


class GapSensor(Protocol):
    """The flex chain of Section 4.1: raw counts -> gap. Called once per new sample."""

    def update(self, sample: FlexSample) -> GapReading: ...


@dataclass(frozen=True, slots=True)
class Measurements:
    """Phase 1: what this tick knows of the world (None: unknown or stale)."""

    t_s: float
    dt_s: float
    verdict: InputVerdict  # ages and freshness of the three inputs
    feeder_ok: bool  # feeder sample fresh, without a problem, plausible
    line_speed_m_s: float  # measured omega R (0 without a usable, plausible sample)
    ticks: int | None  # newest encoder count
    length_m: float  # deployed length from the encoder
    motor_current_a: float | None  # of the newest feeder sample
    gap_m: float | None  # fresh and valid
    flex_counts: int | None  # fresh
    flex_signal: float | None  # fresh
    rov_speed_m_s: float | None  # fresh vehicle telemetry only
    rov_command_m_s: float | None  # the speed command, else the speed
    rov_speed_source: SpeedSource
    depth_m: float | None
    supply_voltage_v: float | None = None  # of the newest feeder sample, when fresh
    rov_water_speed_m_s: float | None = None  # through the water, fresh telemetry only
    brake_engaged: bool = False  # the board reports its brake engaged (fresh sample)
    # how fast the USV and the ROV close in (fresh positions only): the slack it makes
    usv_closing_m_s: float | None = None
    usv: UsvTelemetry | None = None  # the newest USV sample, as received (usv_follow judges it)
    vehicle: VehicleTelemetry | None = None  # the newest vehicle sample, as received
    # line tension from the motor current (controller.feeder.tension_estimate_n), only from a
    # fresh, plausible sample with the motor powered since the last tick (else None)
    tension_n: float | None = None
    flex_in_range: bool = True  # the last flex reading was not trimmed
    flex_reason: str = ""  # why the last flex reading is invalid ('' when valid)
    pwm_applied: float = 0.0  # the duty the board applied (fresh, plausible sample; else 0)


@dataclass(frozen=True, slots=True)
class FeederObservation:
    """What one feeder sample changed: the measured line speed, a re-based count (the ticks
    the count moved by, for a release in progress), a stall latched by this sample, and the
    hardware faults it showed (a board restart, an encoder jump: one sentence each)."""

    line_speed_m_s: float = 0.0
    rebased_by_ticks: int | None = None
    stall_latched: bool = False
    restarted: str = ""  # the board restarted: why the core thinks so
    jumped: str = ""  # the count jumped further than the wheel can turn


def _restart(fb: FeederFeedback, last: FeederFeedback | None) -> str:
    """Why ``fb`` comes from a board that restarted since ``last`` ('' when it does not): its
    boot counter moved on, or its own clock went back."""
    if last is None:
        return ""
    cause = fb.board_reset_cause
    names = "|".join(c.name or "?" for c in type(cause) if c and cause & c) if cause else ""
    why = f" (reset cause {names})" if names else ""
    away = max(fb.t_s - last.t_s, 0.0)
    boot, last_boot = fb.board_boot, last.board_boot
    if boot is not None and last_boot is not None and boot != last_boot:
        return (
            f"the feeder board restarted (boot {last_boot} -> {boot}){why} "
            f"{away:.1f} s after its last sample"
        )
    up, last_up = fb.board_uptime_s, last.board_uptime_s
    if up is not None and last_up is not None and up < last_up:
        return (
            f"the feeder board restarted (its clock went back from {last_up:.1f} s to "
            f"{up:.1f} s){why} {away:.1f} s after its last sample"
        )
    return ""


class FeederMonitor:
    """The feeder board's samples, judged (docs/control.md "Implausible feedback", "Encoder
    stall", "What latches"): owns the length tracker, the stall detector and the
    implausibility verdict. A new sample (seq, t_s) is judged once: first whether the board
    restarted since the last usable sample (its count then starts again: re-based, the length
    doubted), then whether it can be true; an implausible one is not data (the length and the
    stall keep the last plausible sample) and the verdict stays until the next new, plausible
    sample."""

    def __init__(self, config: ControllerConfig, carried: CarriedLength | None = None) -> None:
        self.length = LengthTracker(config.initial_length_m, config.feeder, carried)
        self.stall = EncoderStallDetector()
        self.implausible: str | None = None  # why the newest sample cannot be true
        self._key: tuple[int, float] | None = None  # (seq, t_s) of the last sample judged
        self._previous: FeederFeedback | None = None  # the sample before it (jump reference)
        self._usable: FeederFeedback | None = None  # the last sample with usable numbers
        self._broken = False  # a count jumped since the last counted sample
        self.seen_fresh = False  # a fresh sample has been seen (losing the feeder is a fault)

    def observe(self, fb: FeederFeedback, config: ControllerConfig) -> FeederObservation:
        """Judge a sample; from a usable, plausible one: the length, the stall detector and
        the measured line speed (0 otherwise). Called every tick with the newest sample."""
        if not feedback_numbers_ok(fb):
            return FeederObservation()
        key = (fb.seq, fb.t_s)
        new = key != self._key
        restarted = ""
        if new:
            self._key = key
            restarted = _restart(fb, self._usable)
            self._usable = fb
            if restarted:  # a new count: nothing to compare it with
                self._previous = None
                self.length.restarted(fb.encoder_ticks, fb.t_s, restarted)
            self.implausible = feedback_implausibility(
                fb, self._previous, config.feeder, config.dt_s
            )
            jumped_here = encoder_jump(fb, self._previous, config.feeder, config.dt_s)
            self._broken = self._broken or jumped_here is not None
            self._previous = fb
        if self.implausible is not None:
            return FeederObservation(restarted=restarted)
        before = self.length.ticks
        jumped = self.length.count(fb.encoder_ticks, fb.t_s, config, self._broken) or ""
        self._broken = False
        rebased = fb.encoder_ticks - before if jumped and before is not None else None
        latched = False
        ticks = self.length.ticks
        sc = config.stall
        if new and sc.enabled and ticks is not None:
            was = self.stall.latched
            now = self.stall.update(fb.t_s, ticks, fb.pwm_applied, sc.pwm, sc.time_s)
            latched = now and not was
        speed = line_speed_m_s(fb.wheel_speed_rad_s, config.feeder.wheel_radius_m)
        return FeederObservation(speed, rebased, latched, restarted, jumped)


@dataclass(slots=True)
class GapTracker:
    """The flex chain's last reading (kept between new samples) and the gap's derivative."""

    key: tuple[int, float] | None = None  # (seq, t_s) of the last sample given to the chain
    gap_m: float | None = None
    in_range: bool = True
    reason: str = ""
    signal: float | None = None
    rate: GapRate = field(default_factory=GapRate)

    def observe(self, flex: FlexSample, sensor: GapSensor, rate_tau_s: float) -> None:
        """The flex chain on a new sample (seq, t_s); the last reading is kept otherwise."""
        key = (flex.seq, flex.t_s)
        if key == self.key:
            return
        self.key = key
        reading = sensor.update(flex)
        valid = bool(reading.valid)
        self.gap_m = finite_or_none(reading.gap_m) if valid else None
        self.in_range = bool(reading.in_range)
        self.reason = reading.reason if not valid else ""
        signal = reading.signal_ohm
        self.signal = finite_or_none(float(signal)) if signal is not None else None
        if self.gap_m is not None:
            self.rate.update(self.gap_m, flex.t_s, rate_tau_s)


def tension_n(
    fb: FeederFeedback | None,
    usable: bool,
    motor_powered: bool,
    line_speed: float,
    config: ControllerConfig,
) -> float | None:
    """The line tension from the motor current (controller.feeder.tension_estimate_n) when it
    means something: the estimate on, a fresh, plausible sample without fault bits, a finite
    current, and the motor powered since the last tick (neither braked nor free-wheeling, the
    board's brake off): a braked or unpowered motor carries no current that says anything of
    the line."""
    tc = config.tension
    if not tc.enabled or fb is None or not usable or not motor_powered or fb.brake_engaged:
        return None
    current = fb.motor_current_a
    if not isinstance(current, int | float) or not math.isfinite(current):
        return None
    return tension_estimate_n(
        float(current),
        line_speed,
        config.feeder.wheel_radius_m,
        tc.torque_constant_n_m_a,
        tc.no_load_current_a,
        tc.friction_n,
    )


def measurements(
    inputs_t_s: float,
    dt_s: float,
    fb: FeederFeedback | None,
    flex: FlexSample | None,
    veh: VehicleTelemetry | None,
    usv: UsvTelemetry | None,
    observed: FeederObservation,
    feeder: FeederMonitor,
    gap: GapTracker,
    motor_powered: bool,
    follower: UsvFollower,
    config: ControllerConfig,
) -> Measurements:
    """Phase 1's record from the owners' state after this tick's samples were observed."""
    st = config.staleness
    t = inputs_t_s
    feeder_age = sample_age_s(t, fb.t_s if fb is not None else None)
    problem = feedback_problem(fb) if fb is not None else None
    feeder_fresh = is_fresh(feeder_age, st.feeder_max_age_s)
    flex_age = sample_age_s(t, flex.t_s if flex is not None else None)
    flex_fresh = is_fresh(flex_age, st.flex_max_age_s)
    vehicle_age = sample_age_s(t, veh.t_s if veh is not None else None)
    fresh_veh = (
        veh
        if veh is not None and veh.link_ok and is_fresh(vehicle_age, st.vehicle_max_age_s)
        else None
    )
    rov_speed = finite_or_none(fresh_veh.speed_m_s) if fresh_veh is not None else None
    rov_cmd = finite_or_none(fresh_veh.speed_command_m_s) if fresh_veh is not None else None
    closing = None
    if usv is not None and fresh_veh is not None and not follower.stale(t, usv, fresh_veh):
        closing = finite_or_none(closing_speed_m_s(usv, fresh_veh))
    v_meas = observed.line_speed_m_s
    plausible = feeder.implausible is None
    return Measurements(
        t_s=t,
        dt_s=dt_s,
        verdict=InputVerdict(
            feeder_age,
            flex_age,
            vehicle_age,
            feeder_fresh,
            flex_fresh,
            fresh_veh is not None,
            problem,
            feeder.implausible,
        ),
        feeder_ok=feeder_fresh and problem is None and plausible,
        line_speed_m_s=v_meas,
        ticks=feeder.length.ticks,
        length_m=feeder.length.length_m,
        motor_current_a=fb.motor_current_a if fb is not None else None,
        gap_m=gap.gap_m if flex_fresh else None,
        flex_counts=flex.counts if flex is not None and flex_fresh else None,
        flex_signal=gap.signal if flex_fresh else None,
        rov_speed_m_s=rov_speed,
        rov_command_m_s=rov_cmd if rov_cmd is not None else rov_speed,
        rov_speed_source=fresh_veh.speed_source if fresh_veh is not None else SpeedSource.NONE,
        depth_m=finite_or_none(fresh_veh.depth_m) if fresh_veh is not None else None,
        supply_voltage_v=(
            finite_or_none(fb.supply_voltage_v) if fb is not None and feeder_fresh else None
        ),
        brake_engaged=bool(fb.brake_engaged) if fb is not None and feeder_fresh else False,
        usv_closing_m_s=closing,
        rov_water_speed_m_s=(
            finite_or_none(fresh_veh.water_speed_m_s) if fresh_veh is not None else None
        ),
        usv=usv,
        vehicle=veh,
        tension_n=tension_n(
            fb, feeder_fresh and problem is None and plausible, motor_powered, v_meas, config
        ),
        flex_in_range=gap.in_range,
        flex_reason=gap.reason,
        pwm_applied=fb.pwm_applied if fb is not None and feeder_fresh and plausible else 0.0,
    )
