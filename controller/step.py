"""The pure tick of the feeder controller: measurements and operator commands in, one
FeederCommand and a status out (Figure 14, Sections 3.5, 4.2 and 4.3; docs/control.md).

``FeederController.tick(inputs)`` is six named phases, each handing a small frozen record to
the next (as ros2_controllers' ``update_and_write_commands``):

1. measure (:class:`Measurements`): input ages and verdicts (controller.safety) of the feeder,
   flex and vehicle samples; implausible feeder feedback judged and latched; length from the
   encoder (controller.feeder.LengthCounter); the flex chain on each *new* flex sample; the
   encoder stall detector;
2. apply commands: each operator command answered by a CommandResult (refusals carry one
   clear sentence);
3. supervise release (:class:`ReleaseWatch`): release completion and auto-release (V-system
   stretched for ``release.stretched_time_s``);
4. target (:class:`Targets`): the mode's target gap, the fail-safe verdict, the outer loop's
   requested line speed (controller.modes), the speed bound and the length caps; in gap mode
   the grace without a usable gap (:class:`FlexGrace`) and the tension guard (docs/control.md
   "Two measurements: flex and tension");
5. drive: hold (brake, PWM 0), free-wheel, or acceleration limit -> PI speed loop -> bounded,
   low-pass filtered, rate-limited PWM (controller.feeder.SpeedLoop);
6. report: status, alarms and the TetherStatus for the vehicle link;
7. the USV (when the feeder rides on one, issue 14): ``usv_follow``'s target for it
   (controller.usv).

The controller's state lives in a few records: the feeder's (length counter, stall
detector), the flex chain's last reading, the targets, the brake and free-wheel, the release.

Deterministic: the same inputs give the same outputs. No clock, no I/O; dt is the difference of
consecutive ``t_s`` (the first tick uses 1 / loop_hz), bounded to [0, 1] s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from controller.commands import (
    Alarm,
    AlarmCode,
    CommandResult,
    ControllerStatus,
    InputAges,
    Mode,
    OperatorCommand,
    Release,
    SetMode,
    SetTargets,
    SetUsvFollow,
    Severity,
    Stop,
)
from controller.config import ControllerConfig
from controller.feeder import (
    LengthCounter,
    LengthLimitVerdict,
    SpeedGains,
    SpeedLoop,
    clamp,
    length_limit_verdict,
    line_speed_m_s,
    rate_limit,
    tension_estimate_n,
)
from controller.modes import (
    GapRate,
    HybridGate,
    ReleaseRun,
    TargetGapModel,
    gap_pd_speed_m_s,
    gap_speed_m_s,
    hybrid_speed_m_s,
    length_speed_m_s,
    model_target_gap_m,
    rov_speed_speed_m_s,
)
from controller.safety import (
    AUTO_RELEASE_MODES,
    BRAKED_MODES,
    FREE_MODES,
    GAP_MODES,
    VEHICLE_FALLBACK_MODES,
    VEHICLE_MODES,
    EncoderStallDetector,
    InputVerdict,
    describe_age,
    encoder_travel_allowed_ticks,
    feedback_implausibility,
    feedback_numbers_ok,
    feedback_problem,
    is_fresh,
    refusal_reason,
    sample_age_s,
)
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    SpeedSource,
    TetherStatus,
    UsvTelemetry,
    VehicleTelemetry,
)
from controller.usv import NO_USV, UsvDecision, UsvFollower, UsvState, closing_speed_m_s

__all__ = [
    "FeederController",
    "FlexGrace",
    "GapReading",
    "GapSensor",
    "Measurements",
    "ReleaseWatch",
    "TargetGapModel",
    "Targets",
    "TickInputs",
    "TickOutput",
]

_MAX_DT_S = 1.0
_HOLD = FeederCommand(pwm=0.0, enable=True, brake=True)
_FREE = FeederCommand(pwm=0.0, enable=False, brake=False)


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
class TickInputs:
    """The newest sample of each input at tick time ``t_s`` (None: never received)."""

    t_s: float
    feeder: FeederFeedback | None
    flex: FlexSample | None
    vehicle: VehicleTelemetry | None
    commands: tuple[OperatorCommand, ...] = ()
    usv: UsvTelemetry | None = None  # the USV carrying the feeder (None: a fixed feeder)

    def __post_init__(self) -> None:
        if not math.isfinite(self.t_s):
            raise ValueError(f"TickInputs.t_s must be finite (got {self.t_s})")
        if not isinstance(self.commands, tuple):
            raise ValueError("TickInputs.commands must be a tuple")


@dataclass(frozen=True, slots=True)
class TickOutput:
    feeder_command: FeederCommand
    status: ControllerStatus
    results: tuple[CommandResult, ...]
    tether_status: TetherStatus
    usv: UsvDecision = NO_USV  # the USV's command (controller.usv)


# ---------------------------------------------------------------------------- phase records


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


@dataclass(frozen=True, slots=True)
class ReleaseWatch:
    """Phase 3: the stretched V-system's verdict after any auto-release started."""

    stretched_long: bool  # stretched for release.stretched_time_s, no release started
    auto_refused: str  # why no auto-release started ('' or a parenthesis for the alarm)
    mode: Mode  # the mode the reference target gap below is for
    reference_gap_m: float  # that mode's unshaped target gap (the target phase reuses it)


@dataclass(frozen=True, slots=True)
class FlexGrace:
    """Phase 4, gap mode without a usable gap (flex stale or invalid) and a grace configured
    (``gap.flex_grace_s``): running on the ROV's speed and the tension guard, or why not."""

    active: bool  # the feeder follows the ROV's speed instead of holding
    left_s: float  # grace left after this tick
    why_not: str = ""  # when not active: why the feeder holds (for the alarm)


@dataclass(frozen=True, slots=True)
class Targets:
    """Phase 4: what the drive phase is asked to do."""

    mode: Mode
    gap_m: float  # the mode's target gap (shaped in gap mode)
    failsafe: bool  # hold the feeder: an input the mode needs is stale or faulty
    request_m_s: float  # the outer loop's line speed (0 when held, free or braked)
    max_speed_m_s: float  # configured limit, or the operator's when lower
    limits: LengthLimitVerdict  # caps from the deployed-length limits
    grace: FlexGrace | None = None  # gap mode without a usable gap, a grace configured
    extra_m_s: float = 0.0  # the tension guard's extra payout, included in request_m_s


# ---------------------------------------------------------------------------- state records


@dataclass(slots=True)
class _FeederState:
    """The encoder's length counter, the stall detector, the implausibility latch."""

    length: LengthCounter  # counts plausible samples only
    stall: EncoderStallDetector = field(default_factory=EncoderStallDetector)
    key: tuple[int, float] | None = None  # (seq, t_s) of the last sample judged
    previous: FeederFeedback | None = None  # the sample before it (encoder-jump reference)
    implausible: str | None = None  # why the newest sample cannot be true (latched)


@dataclass(slots=True)
class _FlexState:
    """The flex chain's last reading (kept between new samples) and the gap's derivative."""

    key: tuple[int, float] | None = None  # (seq, t_s) of the last sample given to the chain
    gap_m: float | None = None
    in_range: bool = True
    reason: str = ""
    signal: float | None = None
    rate: GapRate = field(default_factory=GapRate)


@dataclass(slots=True)
class _TargetState:
    """Operator targets, the shaped gap target, the hybrid gate and the target line speed."""

    length_m: float | None = None  # length mode
    gap_override_m: float | None = None  # gap mode
    max_line_speed_m_s: float | None = None  # operator limit (<= the configured one)
    shaped_gap_m: float | None = None  # gap mode: the model's target through the low-pass
    line_speed_m_s: float = 0.0  # after the acceleration limit: what the PI tracks
    hybrid: HybridGate = field(default_factory=HybridGate)


@dataclass(slots=True)
class _BrakeState:
    """Brake and free-wheel: the start is held so the first powered tick starts from rest."""

    braked: bool = True
    free_wheeling: bool = False  # driver disabled (passive_taut)
    zero_since_t_s: float | None = None  # braked mode at zero target speed since


@dataclass(slots=True)
class _DragState:
    """The ROV dragging the line (limits.drag_*): since when the line has been too fast, the
    free-wheel that yields to it, and since when it has been slow enough to resume."""

    over_since_t_s: float | None = None
    yielding: bool = False
    slow_since_t_s: float | None = None
    speed_m_s: float = 0.0  # the line's speed when yielding started (for the alarm)
    target_m_s: float = 0.0  # the target it outran


@dataclass(slots=True)
class _GraceState:
    """The grace budget of gap mode without a usable gap (``gap.flex_grace_s``): seconds
    spent, earned back while the gap is usable."""

    spent_s: float = 0.0


@dataclass(slots=True)
class _ReleaseState:
    run: ReleaseRun | None = None
    stretched_since_t_s: float | None = None


def _finite_or_none(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


class FeederController:
    """The feeder control scheme of Figure 14 plus the comparison modes (Sections 3.5, 4.3)."""

    def __init__(
        self,
        config: ControllerConfig,
        target_gap: TargetGapModel,
        gap_sensor: GapSensor,
        initial_mode: Mode = Mode.HOLD,
    ) -> None:
        if not isinstance(config, ControllerConfig):
            raise ValueError("config must be a ControllerConfig")
        config.validate()
        initial_mode = Mode(initial_mode)
        if initial_mode == Mode.RELEASE:
            raise ValueError("initial_mode cannot be release (it needs a length and a start)")
        self._cfg = config
        self._model = target_gap
        self._sensor = gap_sensor
        self._mode: Mode = initial_mode
        self._previous_mode: Mode | None = None
        self._last_t_s: float | None = None
        self._loop = SpeedLoop(SpeedGains.from_gains(config.gains))
        self._feeder = _FeederState(LengthCounter(config.initial_length_m, config.feeder))
        self._flex = _FlexState()
        self._targets = _TargetState()
        self._brake = _BrakeState()
        self._drag = _DragState()
        self._release = _ReleaseState()
        self._grace = _GraceState()
        self._alarm_since: dict[AlarmCode, float] = {}
        self._limit_override = False
        self._usv = UsvFollower(config.usv)

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> ControllerConfig:
        return self._cfg

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def length_m(self) -> float:
        return self._feeder.length.length_m

    @property
    def integral_m(self) -> float:
        """The speed loop's bounded error sum (for tests and diagnostics)."""
        return self._loop.integral_m

    @property
    def limit_override(self) -> bool:
        """True when the last tick's target speed was cut by a length limit or a speed bound
        faster than the acceleration limit allows (safety over smoothness)."""
        return self._limit_override

    # ------------------------------------------------------------------ configuration
    def apply_config(self, config: ControllerConfig) -> CommandResult:
        """New gains / limits between two ticks; bumpless (the speed loop keeps its output, the
        deployed length is kept; a new wheel radius or tick count re-bases the count)."""
        marker = SetTargets(source="config")
        t = self._last_t_s if self._last_t_s is not None else 0.0
        if not isinstance(config, ControllerConfig):
            return CommandResult(marker, False, "the configuration must be a ControllerConfig", t)
        try:
            config.validate()
        except ValueError as exc:
            return CommandResult(marker, False, f"configuration refused: {exc}", t)
        old = self._cfg
        fs = self._feeder
        if config.feeder != old.feeder:
            if fs.length.ticks is None:
                fs.length = LengthCounter(fs.length.length_m, config.feeder)
            else:
                fs.length.rebase(config.feeder)
        if fs.length.ticks is None and config.initial_length_m != old.initial_length_m:
            fs.length = LengthCounter(config.initial_length_m, config.feeder)
        self._loop.set_gains(SpeedGains.from_gains(config.gains))
        run = self._release.run
        if run is not None:
            top = config.limits.max_line_speed_m_s if run.auto else config.release.max_speed_m_s
            run.speed_m_s = min(run.speed_m_s, top)
        tg = self._targets
        if (
            tg.max_line_speed_m_s is not None
            and tg.max_line_speed_m_s > config.limits.max_line_speed_m_s
        ):
            tg.max_line_speed_m_s = None
        if tg.length_m is not None:
            tg.length_m = clamp(tg.length_m, config.limits.min_length_m, config.limits.max_length_m)
        self._cfg = config
        self._usv.config = config.usv
        return CommandResult(marker, True, "", t)

    # ------------------------------------------------------------------ the tick
    def tick(self, inputs: TickInputs) -> TickOutput:
        """One control period (Figure 14). Called every tick; must not block."""
        # 1. measure: ages and verdicts, length and speed from the encoder, the flex chain
        m = self._measure(inputs)
        # 2. apply commands: each answered (a refusal says why in one sentence)
        results = tuple(self._apply(c, m) for c in inputs.commands)
        # 3. supervise release: end a finished one, start an auto-release when stretched
        watch = self._supervise_release(m)
        # 4. target: target gap, fail-safe verdict, the outer loop's request, the limits
        targets = self._target(m, watch)
        # 5. drive: hold, free-wheel, or acceleration limit -> PI speed loop -> PWM
        command = self._drive(m, targets)
        # 7. the USV: usv_follow's target (before the report: its alarm is reported)
        usv = (
            self._usv.update(m.t_s, inputs.usv, inputs.vehicle)
            if inputs.usv is not None or self._usv.enabled
            else NO_USV
        )
        # 6. report: status, alarms, the TetherStatus for the vehicle
        return self._report(m, targets, watch, command, results, usv)

    # ------------------------------------------------------------------ 1. measure
    def _measure(self, inputs: TickInputs) -> Measurements:
        """Ages and verdicts of the three inputs; the feeder first (a stall latched here
        switches to hold before the commands), then the flex chain, then the vehicle."""
        cfg = self._cfg
        st = cfg.staleness
        t = inputs.t_s
        last = self._last_t_s
        dt = cfg.dt_s if last is None else clamp(t - last, 0.0, _MAX_DT_S)
        self._last_t_s = t

        fb = inputs.feeder
        feeder_age = sample_age_s(t, fb.t_s if fb is not None else None)
        problem = feedback_problem(fb) if fb is not None else None
        feeder_fresh = is_fresh(feeder_age, st.feeder_max_age_s)
        v_meas = self._measure_feeder(fb) if fb is not None else 0.0

        flex = inputs.flex
        if flex is not None:
            self._measure_flex(flex)
        flex_age = sample_age_s(t, flex.t_s if flex is not None else None)
        flex_fresh = is_fresh(flex_age, st.flex_max_age_s)

        veh = inputs.vehicle
        vehicle_age = sample_age_s(t, veh.t_s if veh is not None else None)
        fresh_veh = (
            veh
            if veh is not None and veh.link_ok and is_fresh(vehicle_age, st.vehicle_max_age_s)
            else None
        )
        rov_speed = _finite_or_none(fresh_veh.speed_m_s) if fresh_veh is not None else None
        rov_cmd = _finite_or_none(fresh_veh.speed_command_m_s) if fresh_veh is not None else None
        length = self._feeder.length
        usv = inputs.usv
        closing = None
        if usv is not None and fresh_veh is not None and not self._usv.stale(t, usv, fresh_veh):
            closing = _finite_or_none(closing_speed_m_s(usv, fresh_veh))
        return Measurements(
            t_s=t,
            dt_s=dt,
            verdict=InputVerdict(
                feeder_age,
                flex_age,
                vehicle_age,
                feeder_fresh,
                flex_fresh,
                fresh_veh is not None,
                problem,
                self._feeder.implausible,
            ),
            feeder_ok=feeder_fresh and problem is None and self._feeder.implausible is None,
            line_speed_m_s=v_meas,
            ticks=length.ticks,
            length_m=length.length_m,
            motor_current_a=fb.motor_current_a if fb is not None else None,
            gap_m=self._flex.gap_m if flex_fresh else None,
            flex_counts=flex.counts if flex is not None and flex_fresh else None,
            flex_signal=self._flex.signal if flex_fresh else None,
            rov_speed_m_s=rov_speed,
            rov_command_m_s=rov_cmd if rov_cmd is not None else rov_speed,
            rov_speed_source=fresh_veh.speed_source if fresh_veh is not None else SpeedSource.NONE,
            depth_m=_finite_or_none(fresh_veh.depth_m) if fresh_veh is not None else None,
            supply_voltage_v=(
                _finite_or_none(fb.supply_voltage_v) if fb is not None and feeder_fresh else None
            ),
            brake_engaged=bool(fb.brake_engaged) if fb is not None and feeder_fresh else False,
            usv_closing_m_s=closing,
            rov_water_speed_m_s=(
                _finite_or_none(fresh_veh.water_speed_m_s) if fresh_veh is not None else None
            ),
            usv=usv,
            vehicle=veh,
            tension_n=self._tension_n(fb, feeder_fresh and problem is None, v_meas),
        )

    def _tension_n(self, fb: FeederFeedback | None, usable: bool, v_meas: float) -> float | None:
        """The line tension from the motor current (controller.feeder.tension_estimate_n) when
        it means something: the estimate on, a fresh, plausible sample without fault bits,
        a finite current, and the motor powered since the last tick (neither braked nor
        free-wheeling, the board's brake off): a braked or unpowered motor carries no current
        that says anything of the line."""
        tc = self._cfg.tension
        b = self._brake
        if (
            not tc.enabled
            or fb is None
            or not usable
            or self._feeder.implausible is not None
            or b.braked
            or b.free_wheeling
            or fb.brake_engaged
        ):
            return None
        current = fb.motor_current_a
        if not isinstance(current, int | float) or not math.isfinite(current):
            return None
        return tension_estimate_n(
            float(current),
            v_meas,
            self._cfg.feeder.wheel_radius_m,
            tc.torque_constant_n_m_a,
            tc.no_load_current_a,
            tc.friction_n,
        )

    def _measure_feeder(self, fb: FeederFeedback) -> float:
        """Judge a new sample (controller.safety.feedback_implausibility; the verdict stays
        latched until the next new sample); from a usable, plausible one: the length, the
        stall detector and the measured line speed (0 otherwise). A newly latched stall
        switches to hold."""
        cfg = self._cfg
        if not feedback_numbers_ok(fb):
            return 0.0
        fs = self._feeder
        key = (fb.seq, fb.t_s)
        new = key != fs.key
        if new:
            fs.key = key
            fs.implausible = feedback_implausibility(fb, fs.previous, cfg.feeder, cfg.dt_s)
            fs.previous = fb
        if fs.implausible is not None:
            return 0.0  # not data: the length and the stall keep the last plausible sample
        self._count(fb)
        ticks = fs.length.ticks
        if new:
            sc = cfg.stall
            if sc.enabled and ticks is not None:
                was = fs.stall.latched
                if fs.stall.update(fb.t_s, ticks, fb.pwm_applied, sc.pwm, sc.time_s) and not was:
                    self._switch(Mode.HOLD)
        return line_speed_m_s(fb.wheel_speed_rad_s, cfg.feeder.wheel_radius_m)

    def _count(self, fb: FeederFeedback) -> None:
        """Length from a plausible sample. After implausible ones, a count no motor could have
        reached from the last counted sample (a board reset, a count that stayed jumped)
        re-bases the counter: the length from before the jump is kept (the feeder was held
        meanwhile) and a release in progress keeps its remaining length."""
        length = self._feeder.length
        last_ticks, last_t_s = length.ticks, length.t_s
        if last_ticks is not None and last_t_s is not None:
            dt = fb.t_s - last_t_s
            allowed = encoder_travel_allowed_ticks(dt, self._cfg.feeder, self._cfg.dt_s)
            if abs(fb.encoder_ticks - last_ticks) > allowed:
                length.restart(fb.encoder_ticks, fb.t_s)
                if self._release.run is not None:
                    self._release.run.shift(fb.encoder_ticks - last_ticks)
                return
        length.update(fb.encoder_ticks, fb.t_s)

    def _measure_flex(self, flex: FlexSample) -> None:
        """The flex chain on a new sample (seq, t_s); the last reading is kept otherwise."""
        fl = self._flex
        key = (flex.seq, flex.t_s)
        if key == fl.key:
            return
        fl.key = key
        reading = self._sensor.update(flex)
        valid = bool(reading.valid)
        fl.gap_m = _finite_or_none(reading.gap_m) if valid else None
        fl.in_range = bool(reading.in_range)
        fl.reason = reading.reason if not valid else ""
        signal = reading.signal_ohm
        fl.signal = _finite_or_none(float(signal)) if signal is not None else None
        if fl.gap_m is not None:
            fl.rate.update(fl.gap_m, flex.t_s, self._cfg.gains.gap_rate_tau_s)

    # ------------------------------------------------------------------ 2. apply commands
    def _apply(self, cmd: OperatorCommand, m: Measurements) -> CommandResult:
        cfg = self._cfg
        st = cfg.staleness
        t = m.t_s
        if isinstance(cmd, Stop):  # STOP holds everything tetherctl moves: the USV too
            self._switch(Mode.HOLD)
            self._usv.set_enabled(False)
            return CommandResult(cmd, True, "", t)
        if isinstance(cmd, SetUsvFollow):
            return self._set_usv_follow(cmd, m)
        if isinstance(cmd, SetMode):
            try:
                mode = Mode(cmd.mode)
            except ValueError:
                return CommandResult(cmd, False, f"unknown mode {cmd.mode!r}.", t)
            if mode == Mode.RELEASE:
                return self._release_command(
                    cmd, cfg.release.length_m, cfg.release.speed_m_s, m, clear_stall=True
                )
            reason = refusal_reason(
                mode,
                m.verdict,
                m.gap_m is not None,
                st.feeder_max_age_s,
                st.flex_max_age_s,
                st.vehicle_max_age_s,
            )
            if reason:
                return CommandResult(cmd, False, reason, t)
            target_length: float | None = None
            if mode == Mode.LENGTH:
                target_length = self._feeder.length.length_m
                if cmd.target_length_m is not None:
                    bad = self._length_target_problem(cmd.target_length_m)
                    if bad:
                        return CommandResult(cmd, False, bad, t)
                    target_length = float(cmd.target_length_m)
            self._feeder.stall.clear()
            self._switch(mode)
            if mode == Mode.LENGTH:
                self._targets.length_m = target_length
            return CommandResult(cmd, True, "", t)
        if isinstance(cmd, SetTargets):
            return self._set_targets(cmd, t)
        if isinstance(cmd, Release):
            return self._release_command(cmd, cmd.length_m, cmd.speed_m_s, m, clear_stall=False)
        return CommandResult(cmd, False, f"unknown command {type(cmd).__name__}.", t)

    def _set_usv_follow(self, cmd: SetUsvFollow, m: Measurements) -> CommandResult:
        """usv_follow on (refused, with the reason, unless the USV can follow now) or off."""
        if not isinstance(cmd.enabled, bool):
            return CommandResult(cmd, False, "usv_follow: enabled must be true or false.", m.t_s)
        if cmd.enabled:
            if m.usv is None:
                return CommandResult(
                    cmd, False, "usv_follow refused: this rig has no USV (a fixed feeder).", m.t_s
                )
            why = self._usv.problem(m.t_s, m.usv, m.vehicle)
            if why:
                return CommandResult(cmd, False, f"usv_follow refused: {why}.", m.t_s)
        self._usv.set_enabled(cmd.enabled)
        return CommandResult(cmd, True, "", m.t_s)

    def _length_target_problem(self, target: float) -> str:
        lim = self._cfg.limits
        if not isinstance(target, int | float) or not math.isfinite(target):
            return f"target length must be a finite number of metres (got {target!r})."
        if not lim.min_length_m <= target <= lim.max_length_m:
            return (
                f"target length {target:.2f} m is outside the deployed-length limits "
                f"[{lim.min_length_m:.2f}, {lim.max_length_m:.2f}] m."
            )
        return ""

    def _set_targets(self, cmd: SetTargets, t: float) -> CommandResult:
        cfg = self._cfg
        gc = cfg.gap
        if cmd.gap_override_m is not None:
            g = cmd.gap_override_m
            if not isinstance(g, int | float) or not math.isfinite(g):
                return CommandResult(
                    cmd, False, f"gap override must be a finite number of metres (got {g!r}).", t
                )
            if cmd.clear_gap_override:
                return CommandResult(
                    cmd, False, "gap override and clear_gap_override cannot be given together.", t
                )
            if not gc.min_target_gap_m <= g <= gc.max_target_gap_m:
                return CommandResult(
                    cmd,
                    False,
                    f"gap override {g:.2f} m is outside the "
                    f"allowed targets [{gc.min_target_gap_m:.2f}, "
                    f"{gc.max_target_gap_m:.2f}] m.",
                    t,
                )
        if cmd.target_length_m is not None:
            bad = self._length_target_problem(cmd.target_length_m)
            if bad:
                return CommandResult(cmd, False, bad, t)
            if self._mode != Mode.LENGTH:
                return CommandResult(
                    cmd,
                    False,
                    "a target length applies in length mode only: "
                    "send a length mode command with the target instead.",
                    t,
                )
        if cmd.max_line_speed_m_s is not None:
            s = cmd.max_line_speed_m_s
            top = cfg.limits.max_line_speed_m_s
            if not isinstance(s, int | float) or not math.isfinite(s) or s <= 0.0:
                return CommandResult(
                    cmd, False, f"line speed limit must be a positive number of m/s (got {s!r}).", t
                )
            if s > top:
                return CommandResult(
                    cmd,
                    False,
                    f"line speed limit {s:.2f} m/s is above the "
                    f"feeder's configured limit {top:.2f} m/s.",
                    t,
                )
        tg = self._targets
        if cmd.gap_override_m is not None:
            tg.gap_override_m = float(cmd.gap_override_m)
        if cmd.clear_gap_override:
            tg.gap_override_m = None
        if cmd.target_length_m is not None:
            tg.length_m = float(cmd.target_length_m)
        if cmd.max_line_speed_m_s is not None:
            tg.max_line_speed_m_s = float(cmd.max_line_speed_m_s)
        return CommandResult(cmd, True, "", t)

    def _release_command(
        self,
        cmd: OperatorCommand,
        length_m: float,
        speed_m_s: float,
        m: Measurements,
        clear_stall: bool,
    ) -> CommandResult:
        cfg = self._cfg
        lim = cfg.limits
        st = cfg.staleness
        t, ticks = m.t_s, m.ticks
        fs = self._feeder
        if not isinstance(length_m, int | float) or not math.isfinite(length_m) or length_m <= 0.0:
            return CommandResult(
                cmd,
                False,
                f"release length must be a positive number of metres (got {length_m!r}).",
                t,
            )
        if (
            not isinstance(speed_m_s, int | float)
            or not math.isfinite(speed_m_s)
            or speed_m_s <= 0.0
        ):
            return CommandResult(
                cmd,
                False,
                f"release speed must be a positive number of m/s (got {speed_m_s!r}).",
                t,
            )
        run = self._release.run
        if self._mode == Mode.RELEASE and run is not None:
            rem = (
                run.remaining_m(ticks, fs.length.metres_per_tick)
                if ticks is not None
                else run.length_m
            )
            return CommandResult(
                cmd, False, f"a release is already in progress ({rem:.2f} m remaining).", t
            )
        reason = refusal_reason(
            Mode.RELEASE,
            m.verdict,
            True,
            st.feeder_max_age_s,
            st.flex_max_age_s,
            st.vehicle_max_age_s,
            stall_latched=fs.stall.latched and not clear_stall,
        )
        if reason:
            return CommandResult(cmd, False, reason, t)
        if ticks is None:
            return CommandResult(
                cmd,
                False,
                "release needs the encoder count, and no feeder sample has been received.",
                t,
            )
        length = fs.length.length_m
        if length + length_m > lim.max_length_m:
            return CommandResult(
                cmd,
                False,
                f"release of {length_m:.2f} m refused: the deployed "
                f"length would reach {length + length_m:.2f} m, above the "
                f"maximum {lim.max_length_m:.2f} m.",
                t,
            )
        if clear_stall:
            fs.stall.clear()
        speed = min(float(speed_m_s), cfg.release.max_speed_m_s)
        operator_max = self._targets.max_line_speed_m_s
        if operator_max is not None:
            speed = min(speed, operator_max)
        self._start_release(ticks, float(length_m), speed, False)
        return CommandResult(cmd, True, "", t)

    # ------------------------------------------------------------------ 3. supervise release
    def _supervise_release(self, m: Measurements) -> ReleaseWatch:
        """End a release that reached its count; start an auto-release when the V-system has
        been stretched long enough (gap and length modes, Section 4.2)."""
        cfg = self._cfg
        rc = cfg.release
        rs = self._release
        ticks, gap = m.ticks, m.gap_m
        if (
            self._mode == Mode.RELEASE
            and rs.run is not None
            and ticks is not None
            and rs.run.done(ticks, m.line_speed_m_s, rc.done_speed_m_s)
        ):
            self._finish_release(m.length_m)
        # stretched = at the V's mechanical limit AND well above the mode's (unshaped) target
        mode = self._mode
        ref_target = self._reference_target_gap_m(mode, m)
        stretched = (
            gap is not None
            and gap >= rc.stretched_gap_m
            and gap >= ref_target + rc.stretched_margin_m
        )
        if not stretched:
            rs.stretched_since_t_s = None
        elif rs.stretched_since_t_s is None:
            rs.stretched_since_t_s = m.t_s
        stretched_long = (
            rs.stretched_since_t_s is not None
            and m.t_s - rs.stretched_since_t_s >= rc.stretched_time_s
        )
        if not (
            stretched_long
            and rc.auto_enabled
            and mode in AUTO_RELEASE_MODES
            and m.feeder_ok
            and not self._feeder.stall.latched
            and ticks is not None
        ):
            return ReleaseWatch(stretched_long, "", mode, ref_target)
        if m.length_m + rc.length_m > cfg.limits.max_length_m:
            why = " (auto-release impossible: it would exceed the maximum length)"
            return ReleaseWatch(True, why, mode, ref_target)
        self._start_release(ticks, rc.length_m, self._auto_release_speed_m_s(m), True)
        rs.stretched_since_t_s = None
        return ReleaseWatch(False, "", mode, ref_target)

    # ------------------------------------------------------------------ 4. target
    def _target(self, m: Measurements, watch: ReleaseWatch) -> Targets:
        """The mode's target gap (shaped in gap mode), the fail-safe verdict, the outer loop's
        request and the limits it will be bounded by."""
        cfg = self._cfg
        lim = cfg.limits
        mode = self._mode
        gap = m.gap_m
        # the model is a function of the speed alone: reuse phase 3's target unless a release
        # started or ended there (the model costs a table interpolation)
        target_gap = (
            watch.reference_gap_m if watch.mode == mode else self._reference_target_gap_m(mode, m)
        )
        if mode == Mode.GAP and self._targets.gap_override_m is None and cfg.gap.target_tau_s > 0:
            target_gap = self._shape_target(target_gap, gap, m.dt_s)
        grace = self._flex_grace(mode, m)
        failsafe = (
            self._feeder.stall.latched
            or not m.feeder_ok
            or (mode in GAP_MODES and gap is None and not (grace is not None and grace.active))
            or (mode in VEHICLE_MODES and m.rov_command_m_s is None)
        )
        vmax = lim.max_line_speed_m_s
        operator_max = self._targets.max_line_speed_m_s
        if operator_max is not None:
            vmax = min(vmax, operator_max)
        limits = length_limit_verdict(
            m.length_m,
            lim.min_length_m,
            lim.max_length_m,
            lim.max_line_accel_m_s2,
            cfg.gains.approach_kp_1_s,
            self._feeder.length.metres_per_tick,
        )
        # the outer loops run only when they drive the motor (the hybrid gate keeps time)
        powered = not failsafe and mode not in FREE_MODES and mode not in BRAKED_MODES
        request = self._outer(mode, m, target_gap) if powered else 0.0
        extra = 0.0
        if powered and mode == Mode.GAP:
            # the tension guard: the flex cannot say how stretched the V is beyond its range
            # (trimmed at the high end), or says nothing (on the grace); the tension can
            trimmed_high = gap is not None and not self._flex.in_range and gap > target_gap
            if trimmed_high or gap is None:
                extra = self._tension_extra_m_s(m.tension_n)
        return Targets(mode, target_gap, failsafe, request + extra, vmax, limits, grace, extra)

    def _flex_grace(self, mode: Mode, m: Measurements) -> FlexGrace | None:
        """Gap mode without a usable gap (docs/control.md "Two measurements: flex and
        tension"): follow the ROV's speed for at most ``gap.flex_grace_s`` (a budget: spent
        while the gap is unusable, earned back while it is usable), and only with the two
        other measurements, the ROV's speed and a tension estimate. None: no grace
        configured, not gap mode, or the gap is usable; inactive: hold, as without a grace."""
        budget = self._cfg.gap.flex_grace_s
        g = self._grace
        if m.gap_m is not None:
            g.spent_s = max(g.spent_s - m.dt_s, 0.0)
            return None
        if mode != Mode.GAP or budget <= 0.0:
            return None
        left = max(budget - g.spent_s, 0.0)
        if not m.feeder_ok or self._feeder.stall.latched:
            return FlexGrace(False, left, "the feeder feedback is unusable")
        if g.spent_s + m.dt_s > budget + 1e-9:
            g.spent_s = budget
            return FlexGrace(False, 0.0, f"its {budget:.2f} s grace is spent")
        if m.rov_speed_m_s is None:
            return FlexGrace(False, left, "no ROV speed to follow instead")
        if m.tension_n is None and not self._drag.yielding:  # yielding: dragged, so taut
            return FlexGrace(
                False, left, "no tension estimate to guard it (the motor is not powered)"
            )
        g.spent_s += m.dt_s
        return FlexGrace(True, max(budget - g.spent_s, 0.0))

    def _tension_extra_m_s(self, tension_n: float | None) -> float:
        """The tension guard's extra payout: ``tension.payout_gain_m_s_n`` per newton of the
        estimate above ``tension.stretched_n``, at most ``tension.max_extra_m_s``."""
        tc = self._cfg.tension
        if tension_n is None or tension_n <= tc.stretched_n:
            return 0.0
        return min(tc.payout_gain_m_s_n * (tension_n - tc.stretched_n), tc.max_extra_m_s)

    def _shape_target(self, model_target_m: float, gap: float | None, dt: float) -> float:
        """Gap mode: the model's target through a first-order low-pass (tau = target_tau_s),
        started from the measured gap on entering the mode (no step in the gap error)."""
        gc = self._cfg.gap
        tg = self._targets
        if tg.shaped_gap_m is None:
            start = gap if gap is not None else model_target_m
            tg.shaped_gap_m = clamp(start, gc.min_target_gap_m, gc.max_target_gap_m)
        else:
            alpha = 1.0 - math.exp(-dt / gc.target_tau_s)
            tg.shaped_gap_m += alpha * (model_target_m - tg.shaped_gap_m)
        return tg.shaped_gap_m

    def _reference_target_gap_m(self, mode: Mode, m: Measurements) -> float:
        """The mode's target gap before reference shaping: the operator override (gap mode),
        the fixed PD target (gap_pd), else the steady-state model at the ROV's speed through
        the water when known, else its surge speed (the speed command for hybrid), bounded;
        the fallback without a speed."""
        gc = self._cfg.gap
        override = self._targets.gap_override_m
        if override is not None and mode == Mode.GAP:
            return override
        if mode == Mode.GAP_PD:
            return gc.gap_pd_target_m
        water = m.rov_water_speed_m_s
        if mode == Mode.HYBRID:
            speed = m.rov_command_m_s
        else:  # the V-system is shaped by the water flowing past it (Section 2)
            speed = water if water is not None else m.rov_speed_m_s
        target, _ = model_target_gap_m(
            self._model, speed, gc.fallback_gap_m, gc.min_target_gap_m, gc.max_target_gap_m
        )
        return target

    def _auto_release_speed_m_s(self, m: Measurements) -> float:
        """Auto-release speed: never slower than the line speed already targeted or than the
        ROV (plus a margin), else the release would not relieve a stretched V-system; at least
        ``release.speed_m_s``; bounded by the configured and operator line-speed limits."""
        rc = self._cfg.release
        tg = self._targets
        speed = max(rc.speed_m_s, abs(tg.line_speed_m_s) + rc.auto_speed_margin_m_s)
        if m.rov_speed_m_s is not None:
            speed = max(speed, abs(m.rov_speed_m_s) + rc.auto_speed_margin_m_s)
        top = self._cfg.limits.max_line_speed_m_s
        if tg.max_line_speed_m_s is not None:
            top = min(top, tg.max_line_speed_m_s)
        return min(speed, top)

    def _outer(self, mode: Mode, m: Measurements, target_gap: float) -> float:
        """The mode's outer loop (controller.modes): the requested line speed."""
        g = self._cfg.gains
        gap = m.gap_m
        rov_speed, rov_cmd = m.rov_speed_m_s, m.rov_command_m_s
        # the USV and the ROV closing in slacken the tether at that speed: haul it in
        closing = m.usv_closing_m_s
        usv_ff = self._cfg.usv.feedforward * closing if closing is not None else 0.0
        if mode == Mode.GAP and gap is None and rov_speed is not None:
            # on the grace (the only way here unheld): the line follows the separation rate,
            # the gap loop's steady state (the ROV's speed with a fixed feeder, the opening
            # speed of the USV and the ROV with one; the tension guard is added by the caller)
            return -closing if closing is not None else rov_speed
        if mode == Mode.GAP and gap is not None:
            gc = self._cfg.gap
            still = rov_speed is not None and abs(rov_speed) < gc.still_speed_m_s
            return (
                gap_speed_m_s(
                    gap,
                    target_gap,
                    g.gap_kp_1_s,
                    g.gap_feedforward,
                    rov_speed,
                    gc.still_payout_deadband_m if still else 0.0,
                )
                - usv_ff
            )
        if mode == Mode.LENGTH:
            target = self._targets.length_m
            return length_speed_m_s(
                m.length_m, target if target is not None else m.length_m, g.length_kp_1_s
            )
        run = self._release.run
        if mode == Mode.RELEASE and run is not None and m.ticks is not None:
            return run.request_m_s(
                m.ticks,
                self._feeder.length.metres_per_tick,
                self._cfg.limits.max_line_accel_m_s2,
                g.approach_kp_1_s,
            )
        if mode == Mode.ROV_SPEED and rov_cmd is not None:
            return rov_speed_speed_m_s(rov_cmd, g.rov_speed_gain)
        if mode == Mode.GAP_PD and gap is not None:
            rate = self._flex.rate.rate_m_s
            return gap_pd_speed_m_s(gap, target_gap, rate, g.gap_pd_kp_1_s, g.gap_pd_kd)
        if mode == Mode.HYBRID and gap is not None:
            gc = self._cfg.gap
            active = self._targets.hybrid.p_active(
                gap, target_gap, m.t_s, gc.hybrid_taut_margin_m, gc.hybrid_slack_time_s
            )
            return hybrid_speed_m_s(
                gap,
                target_gap,
                self._flex.rate.rate_m_s,
                rov_cmd if rov_cmd is not None else 0.0,
                active,
                g.hybrid_gap_kp_1_s,
                g.hybrid_gap_kd,
                g.hybrid_speed_kp,
            )
        return 0.0

    # ------------------------------------------------------------------ 5. drive
    def _drive(self, m: Measurements, tg: Targets) -> FeederCommand:
        """The feeder command: hold on a fail-safe, free-wheel, else the inner loop."""
        self._limit_override = False
        if tg.failsafe:
            return self._hold_now()
        if tg.mode in FREE_MODES:
            return self._drive_free(m, tg.limits)
        return self._drive_powered(m, tg)

    def _drive_free(self, m: Measurements, lv: LengthLimitVerdict) -> FeederCommand:
        """Unpowered (passive_taut): ramp the PWM to 0, then disable the driver; brake at the
        length limits (free-wheeling never passes them)."""
        b = self._brake
        b.zero_since_t_s = None
        self._drag = _DragState()  # unpowered anyway: nothing to yield
        self._targets.line_speed_m_s = 0.0  # unpowered: no target speed
        if lv.at_max or (lv.at_min and m.line_speed_m_s < 0.0):
            return self._hold_now()
        if b.free_wheeling or b.braked or self._loop.pwm == 0.0:
            b.braked = False
            b.free_wheeling = True
            self._loop.reset(0.0)
            return _FREE
        pwm = self._loop.slew_to_zero(m.dt_s)
        if pwm == 0.0:
            b.free_wheeling = True
            return _FREE
        return FeederCommand(pwm=pwm, enable=True, brake=False)

    def _drive_powered(self, m: Measurements, tg: Targets) -> FeederCommand:
        """Bound the request (speed, length caps), limit its acceleration, track it with the
        PI speed loop; braked modes brake once slow (or after brake_after_s at zero)."""
        lim = self._cfg.limits
        lv = tg.limits
        b = self._brake
        ts = self._targets
        vmax = tg.max_speed_m_s
        braked_mode = tg.mode in BRAKED_MODES
        v_req = clamp(tg.request_m_s, -vmax, vmax)
        limit_stop = (v_req > 0.0 and lv.at_max) or (v_req < 0.0 and lv.at_min)
        v_req = clamp(v_req, -lv.haulin_cap_m_s, lv.payout_cap_m_s)
        if limit_stop:
            return self._hold_now()
        if b.braked and (braked_mode or v_req == 0.0):
            self._drag = _DragState()
            return _HOLD
        v_meas = m.line_speed_m_s
        if not braked_mode and self._yield_to_drag(m, v_req):
            return _FREE
        if b.braked or b.free_wheeling:
            # leave the brake / free-wheel: start from the measured speed, PWM 0
            b.braked = b.free_wheeling = False
            ts.line_speed_m_s = clamp(v_meas, -vmax, vmax)
            self._loop.reset(0.0, ts.line_speed_m_s, v_meas)
        v_t = rate_limit(v_req, ts.line_speed_m_s, lim.max_line_accel_m_s2 * m.dt_s)
        hi = min(vmax, lv.payout_cap_m_s)
        lo = -min(vmax, lv.haulin_cap_m_s)
        if v_t > hi or v_t < lo:
            self._limit_override = True
            v_t = clamp(v_t, lo, hi)
        ts.line_speed_m_s = v_t
        if not braked_mode and self._dragged(m, v_t):
            return _FREE
        if braked_mode and v_t == 0.0:
            if b.zero_since_t_s is None:
                b.zero_since_t_s = m.t_s
            if abs(v_meas) <= lim.brake_speed_m_s or m.t_s - b.zero_since_t_s >= lim.brake_after_s:
                return self._hold_now()
        else:
            b.zero_since_t_s = None
        return FeederCommand(self._loop.update(v_t, v_meas, m.dt_s), True, False)

    def _dragged(self, m: Measurements, v_t: float) -> bool:
        """The line has gone out faster than the tracked target ``v_t`` (0 when hauling in: a
        slow haul-in is the motor's limit, not a drag) by more than limits.drag_margin_m_s for
        limits.drag_time_s: the ROV drags it. Start yielding
        (free-wheel) instead of hauling against the ROV with the motor's whole force."""
        lim = self._cfg.limits
        d = self._drag
        if m.line_speed_m_s <= max(v_t, 0.0) + lim.drag_margin_m_s:  # hauling in: never
            d.over_since_t_s = None
            return False
        if d.over_since_t_s is None:
            d.over_since_t_s = m.t_s
        if m.t_s - d.over_since_t_s < lim.drag_time_s - 1e-9:
            return False
        self._drag = _DragState(yielding=True, speed_m_s=m.line_speed_m_s, target_m_s=v_t)
        self._free_now()
        return True

    def _yield_to_drag(self, m: Measurements, v_req: float) -> bool:
        """While yielding: keep free-wheeling until the line has been no faster than the
        (bounded) request plus half the margin for limits.drag_resume_s; then powered control
        resumes from the measured speed (the free-wheel exit of :meth:`_drive_powered`)."""
        d = self._drag
        if not d.yielding:
            return False
        lim = self._cfg.limits
        d.speed_m_s = max(d.speed_m_s, m.line_speed_m_s)
        if m.line_speed_m_s > max(v_req, 0.0) + 0.5 * lim.drag_margin_m_s:
            d.slow_since_t_s = None
        elif d.slow_since_t_s is None:
            d.slow_since_t_s = m.t_s
        if d.slow_since_t_s is not None and m.t_s - d.slow_since_t_s >= lim.drag_resume_s - 1e-9:
            self._drag = _DragState()
            return False
        self._free_now()
        return True

    def _free_now(self) -> None:
        """Disable the driver now (free-wheel); the speed loop restarts from the measured
        speed when powered control resumes."""
        b = self._brake
        b.braked = False
        b.free_wheeling = True
        b.zero_since_t_s = None
        self._targets.line_speed_m_s = 0.0
        self._loop.reset(0.0)

    def _hold_now(self) -> FeederCommand:
        """Brake now, PWM 0; the speed loop restarts from rest when the brake is released."""
        b = self._brake
        b.braked = True
        b.free_wheeling = False
        b.zero_since_t_s = None
        self._drag = _DragState()
        self._targets.line_speed_m_s = 0.0
        self._loop.reset(0.0)
        return _HOLD

    # ------------------------------------------------------------------ 6. report
    def _report(
        self,
        m: Measurements,
        tg: Targets,
        watch: ReleaseWatch,
        command: FeederCommand,
        results: tuple[CommandResult, ...],
        usv: UsvDecision,
    ) -> TickOutput:
        """Status, alarms and the TetherStatus for the vehicle link."""
        cfg = self._cfg
        v = m.verdict
        alarms = self._alarms(m, tg, watch, usv)
        run = self._release.run
        releasing = run is not None and self._mode == Mode.RELEASE
        status = ControllerStatus(
            t_s=m.t_s,
            mode=self._mode,
            previous_mode=run.return_mode if run is not None and releasing else self._previous_mode,
            failsafe=tg.failsafe,
            gap_m=m.gap_m,
            target_gap_m=tg.gap_m,
            length_m=m.length_m,
            target_length_m=self._targets.length_m if self._mode == Mode.LENGTH else None,
            line_speed_m_s=m.line_speed_m_s,
            target_line_speed_m_s=self._targets.line_speed_m_s,
            pwm_command=command.pwm,
            rov_speed_m_s=m.rov_speed_m_s,
            rov_speed_source=m.rov_speed_source,
            depth_m=m.depth_m,
            flex_counts=m.flex_counts,
            flex_signal=m.flex_signal,
            release_remaining_m=(
                run.remaining_m(m.ticks, self._feeder.length.metres_per_tick)
                if run is not None and m.ticks is not None
                else None
            ),
            ages=InputAges(flex_s=v.flex_age_s, feeder_s=v.feeder_age_s, vehicle_s=v.vehicle_age_s),
            alarms=alarms,
            usv_state=usv.state.value,
            usv_offset_m=usv.offset_m,
        )
        healthy = not tg.failsafe and all(a.severity != Severity.CRITICAL for a in alarms)
        tension: float | None = None
        tc = cfg.tension
        current = m.motor_current_a
        if (
            tc.enabled
            and current is not None
            and m.feeder_ok
            and command.enable
            and not command.brake
            and math.isfinite(current)
        ):
            tension = tension_estimate_n(
                current,
                m.line_speed_m_s,
                cfg.feeder.wheel_radius_m,
                tc.torque_constant_n_m_a,
                tc.no_load_current_a,
                tc.friction_n,
            )
        tether = TetherStatus(
            t_s=m.t_s,
            length_m=m.length_m,
            line_speed_m_s=m.line_speed_m_s,
            gap_m=m.gap_m,
            tension_estimate_n=tension,
            healthy=healthy,
            mode=self._mode.value,
            braked=command.brake or m.brake_engaged,
            free_wheeling=not command.enable,
            at_min_length=tg.limits.at_min,
            supply_voltage_v=m.supply_voltage_v,
            motor_current_a=(
                _finite_or_none(m.motor_current_a)
                if m.feeder_ok and m.motor_current_a is not None
                else None
            ),
        )
        return TickOutput(command, status, results, tether, usv)

    # ------------------------------------------------------------------ mode changes
    def _switch(self, mode: Mode) -> None:
        """Change mode; the inner loop keeps its state (bumpless), the outer loops restart."""
        if mode == self._mode:
            return
        if self._mode != Mode.RELEASE:
            self._previous_mode = self._mode
        self._mode = mode
        if mode != Mode.RELEASE:
            self._release.run = None
        self._flex.rate.reset()
        self._targets.hybrid.reset()
        self._targets.shaped_gap_m = None
        self._brake.zero_since_t_s = None

    def _start_release(self, ticks: int, length_m: float, speed_m_s: float, auto: bool) -> None:
        return_mode = self._mode
        self._switch(Mode.RELEASE)
        self._previous_mode = return_mode
        self._release.run = ReleaseRun(
            ticks, length_m, speed_m_s, self._feeder.length.metres_per_tick, return_mode, auto
        )

    def _finish_release(self, length_m: float) -> None:
        run = self._release.run
        if run is None:
            return
        back = run.return_mode
        self._release.run = None
        self._mode = back
        self._previous_mode = Mode.RELEASE
        self._flex.rate.reset()
        self._targets.hybrid.reset()
        self._targets.shaped_gap_m = None
        if back == Mode.LENGTH:
            self._targets.length_m = length_m  # keep the released cable

    def _grace_message(self, m: Measurements, tg: Targets, flex_why: str) -> str:
        """GAP_DEGRADED: what gap mode runs on instead of the gap, and for how long."""
        tc = self._cfg.tension
        grace = tg.grace
        left = grace.left_s if grace is not None else 0.0
        rov = m.rov_speed_m_s if m.rov_speed_m_s is not None else 0.0
        tension = m.tension_n if m.tension_n is not None else 0.0
        if tg.extra_m_s > 0.0:
            guard = (
                f"plus {tg.extra_m_s:.2f} m/s more for a tension estimate of {tension:.2f} N "
                f"(stretched above {tc.stretched_n:.2f} N)"
            )
        else:
            guard = f"tension estimate {tension:.2f} N (stretched above {tc.stretched_n:.2f} N)"
        return (
            f"Gap mode without the gap ({flex_why}): the feeder follows the ROV's speed "
            f"({rov:+.2f} m/s), {guard}; it holds in {left:.2f} s unless the flex returns."
        )

    def _alarms(
        self, m: Measurements, tg: Targets, watch: ReleaseWatch, usv: UsvDecision
    ) -> tuple[Alarm, ...]:
        """The active alarms, each with the time it became active (kept while it lasts)."""
        cfg = self._cfg
        st = cfg.staleness
        v = m.verdict
        mode = tg.mode
        gap = m.gap_m
        active: list[tuple[AlarmCode, Severity, str]] = []
        if not v.feeder_fresh:
            why = describe_age("feeder", v.feeder_age_s, st.feeder_max_age_s)
            active.append((AlarmCode.FEEDER_STALE, Severity.CRITICAL, f"Feeder held: {why}."))
        if v.feeder_problem is not None:
            active.append(
                (AlarmCode.FEEDER_FAULT, Severity.CRITICAL, f"Feeder held: {v.feeder_problem}.")
            )
        if v.feeder_implausible is not None:
            active.append(
                (
                    AlarmCode.FEEDER_IMPLAUSIBLE,
                    Severity.CRITICAL,
                    f"Feeder held: implausible feedback, the {v.feeder_implausible}; it clears "
                    f"on the next plausible sample.",
                )
            )
        if self._feeder.stall.latched:
            active.append(
                (
                    AlarmCode.ENCODER_STALL,
                    Severity.CRITICAL,
                    f"Motor off: PWM of at least {cfg.stall.pwm:.2f} was applied for "
                    f"{cfg.stall.time_s:.2f} s without an encoder tick; send a mode "
                    f"command to clear.",
                )
            )
        grace = tg.grace
        if mode in GAP_MODES and gap is None:
            flex_why = (
                describe_age("flex", v.flex_age_s, st.flex_max_age_s)
                if not v.flex_fresh
                else f"the flex reading is invalid ({self._flex.reason or 'no gap'})"
            )
            if grace is not None and grace.active:
                active.append(
                    (AlarmCode.GAP_DEGRADED, Severity.WARNING, self._grace_message(m, tg, flex_why))
                )
            else:
                # exactly as without a grace; with one, why it could not bridge the gap
                why_not = f"; no grace: {grace.why_not}" if grace is not None else ""
                code = AlarmCode.FLEX_STALE if not v.flex_fresh else AlarmCode.GAP_OUT_OF_RANGE
                msg = f"Feeder held ({mode.value} mode needs the gap): {flex_why}{why_not}."
                active.append((code, Severity.CRITICAL, msg))
        if v.flex_fresh and gap is not None and not self._flex.in_range:
            guard = (
                f" The tension estimate ({m.tension_n:.2f} N, above "
                f"{cfg.tension.stretched_n:.2f} N) says the V-system is stretched: the feeder "
                f"pays out {tg.extra_m_s:.2f} m/s more."
                if tg.extra_m_s > 0.0 and m.tension_n is not None
                else ""
            )
            active.append(
                (
                    AlarmCode.GAP_OUT_OF_RANGE,
                    Severity.WARNING,
                    "The flex signal is outside the calibrated range (trimmed); the gap shown "
                    f"is the range's end.{guard}",
                )
            )
        if mode in VEHICLE_MODES and not v.vehicle_fresh:
            why = describe_age("vehicle telemetry", v.vehicle_age_s, st.vehicle_max_age_s)
            active.append(
                (
                    AlarmCode.VEHICLE_STALE,
                    Severity.CRITICAL,
                    f"Feeder held ({mode.value} mode needs the ROV speed): {why}.",
                )
            )
        elif (
            mode in VEHICLE_FALLBACK_MODES
            and m.rov_speed_m_s is None
            and not (mode == Mode.GAP and self._targets.gap_override_m is not None)
        ):
            why = (
                describe_age("vehicle telemetry", v.vehicle_age_s, st.vehicle_max_age_s)
                if not v.vehicle_fresh
                else "the vehicle reports no speed"
            )
            active.append(
                (
                    AlarmCode.VEHICLE_STALE,
                    Severity.WARNING,
                    f"Gap target falls back to {cfg.gap.fallback_gap_m:.2f} m: {why}.",
                )
            )
        if tg.limits.at_max:
            active.append(
                (
                    AlarmCode.LENGTH_MAX,
                    Severity.WARNING,
                    f"Deployed length at the maximum {cfg.limits.max_length_m:.2f} m: "
                    f"no further payout.",
                )
            )
        if tg.limits.at_min:
            active.append(
                (
                    AlarmCode.LENGTH_MIN,
                    Severity.WARNING,
                    f"Deployed length at the minimum {cfg.limits.min_length_m:.2f} m: "
                    f"no further haul-in.",
                )
            )
        if watch.stretched_long:
            active.append(
                (
                    AlarmCode.STRETCHED,
                    Severity.WARNING,
                    f"V-system stretched (gap >= {cfg.release.stretched_gap_m:.2f} m) for "
                    f"{cfg.release.stretched_time_s:.0f} s or more{watch.auto_refused}.",
                )
            )
        if usv.state == UsvState.HELD:
            active.append(
                (AlarmCode.USV_HELD, Severity.WARNING, f"USV holds position: {usv.reason}.")
            )
        d = self._drag
        if d.yielding:
            active.append(
                (
                    AlarmCode.LINE_DRAGGED,
                    Severity.CRITICAL,
                    f"The ROV is dragging the line out at up to {d.speed_m_s:.2f} m/s, faster than "
                    f"the feeder's {d.target_m_s:.2f} m/s target: the feeder free-wheels "
                    f"instead of hauling against it, and resumes once the line slows.",
                )
            )
        codes = {code for code, _, _ in active}
        for code in list(self._alarm_since):
            if code not in codes:
                del self._alarm_since[code]
        out = []
        for code, sev, msg in active:
            since = self._alarm_since.setdefault(code, m.t_s)
            out.append(Alarm(code, sev, msg, since))
        return tuple(out)
