"""The pure tick of the feeder controller: measurements and operator commands in, one
FeederCommand and a status out (Figure 14, Sections 3.5, 4.2 and 4.3; docs/control.md).

``FeederController.tick(inputs)`` runs, in this order:

1. input ages and verdicts (controller.safety): feeder, flex, vehicle; length from the encoder
   (controller.feeder.LengthCounter); the flex chain on each *new* flex sample; stall detector;
2. operator commands, each answered by a CommandResult (refusals carry one clear sentence);
3. release completion and auto-release (V-system stretched for ``release.stretched_time_s``);
4. the fail-safes (hold the feeder: brake, PWM 0) or the mode's outer loop (controller.modes)
   -> requested line speed -> speed bound, length caps, acceleration limit -> PI speed loop ->
   bounded, low-pass filtered, rate-limited PWM (controller.feeder.SpeedLoop);
5. status, alarms and the TetherStatus for the vehicle link.

Deterministic: the same inputs give the same outputs. No clock, no I/O; dt is the difference of
consecutive ``t_s`` (the first tick uses 1 / loop_hz), bounded to [0, 1] s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
    Severity,
    Stop,
)
from controller.config import ControllerConfig
from controller.feeder import (
    LengthCounter,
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
    VehicleTelemetry,
)

__all__ = [
    "FeederController",
    "GapReading",
    "GapSensor",
    "TargetGapModel",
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
        self._length = LengthCounter(config.initial_length_m, config.feeder)
        self._loop = SpeedLoop(SpeedGains.from_gains(config.gains))
        self._v_target = 0.0
        self._braked = True  # start held: the first powered tick starts from rest (bumpless)
        self._disabled = False
        self._zero_since_t_s: float | None = None
        self._last_t_s: float | None = None
        self._flex_key: tuple[int, float] | None = None
        self._feeder_key: tuple[int, float] | None = None
        self._gap_m: float | None = None
        self._gap_in_range = True
        self._flex_reason = ""
        self._flex_signal: float | None = None
        self._gap_rate = GapRate()
        self._hybrid = HybridGate()
        self._target_length_m: float | None = None
        self._gap_override_m: float | None = None
        self._operator_max_speed_m_s: float | None = None
        self._release: ReleaseRun | None = None
        self._stall = EncoderStallDetector()
        self._stretched_since_t_s: float | None = None
        self._alarm_since: dict[AlarmCode, float] = {}
        self._last_output: TickOutput | None = None
        self._target_filt_m: float | None = None
        self._limit_override = False

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> ControllerConfig:
        return self._cfg

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def length_m(self) -> float:
        return self._length.length_m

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
        if config.feeder != old.feeder:
            if self._length.ticks is None:
                self._length = LengthCounter(self._length.length_m, config.feeder)
            else:
                self._length.rebase(config.feeder)
        if self._length.ticks is None and config.initial_length_m != old.initial_length_m:
            self._length = LengthCounter(config.initial_length_m, config.feeder)
        self._loop.set_gains(SpeedGains.from_gains(config.gains))
        if self._release is not None:
            top = (
                config.limits.max_line_speed_m_s
                if self._release.auto
                else config.release.max_speed_m_s
            )
            self._release.speed_m_s = min(self._release.speed_m_s, top)
        if (
            self._operator_max_speed_m_s is not None
            and self._operator_max_speed_m_s > config.limits.max_line_speed_m_s
        ):
            self._operator_max_speed_m_s = None
        if self._target_length_m is not None:
            self._target_length_m = clamp(
                self._target_length_m, config.limits.min_length_m, config.limits.max_length_m
            )
        self._cfg = config
        return CommandResult(marker, True, "", t)

    # ------------------------------------------------------------------ the tick
    def tick(self, inputs: TickInputs) -> TickOutput:
        cfg = self._cfg
        lim = cfg.limits
        t = inputs.t_s
        last = self._last_t_s
        dt = cfg.dt_s if last is None else clamp(t - last, 0.0, _MAX_DT_S)
        self._last_t_s = t
        R = cfg.feeder.wheel_radius_m
        mpt = self._length.metres_per_tick

        # 1. inputs ---------------------------------------------------------------
        fb = inputs.feeder
        feeder_age = sample_age_s(t, fb.t_s if fb is not None else None)
        problem = feedback_problem(fb) if fb is not None else None
        feeder_fresh = is_fresh(feeder_age, cfg.staleness.feeder_max_age_s)
        v_meas = 0.0
        ticks: int | None = self._length.ticks
        if fb is not None and feedback_numbers_ok(fb):
            v_meas = line_speed_m_s(fb.wheel_speed_rad_s, R)
            self._length.update(fb.encoder_ticks, fb.t_s)
            ticks = self._length.ticks
            key = (fb.seq, fb.t_s)
            if key != self._feeder_key:
                self._feeder_key = key
                if cfg.stall.enabled and ticks is not None:
                    was = self._stall.latched
                    if (
                        self._stall.update(
                            fb.t_s, ticks, fb.pwm_applied, cfg.stall.pwm, cfg.stall.time_s
                        )
                        and not was
                    ):
                        self._switch(Mode.HOLD)
        feeder_ok = feeder_fresh and problem is None
        length = self._length.length_m

        flex = inputs.flex
        if flex is not None:
            fkey = (flex.seq, flex.t_s)
            if fkey != self._flex_key:
                self._flex_key = fkey
                reading = self._sensor.update(flex)
                valid = bool(reading.valid)
                self._gap_m = _finite_or_none(reading.gap_m) if valid else None
                self._gap_in_range = bool(reading.in_range)
                self._flex_reason = reading.reason if not valid else ""
                signal = reading.signal_ohm
                self._flex_signal = _finite_or_none(float(signal)) if signal is not None else None
                if self._gap_m is not None:
                    self._gap_rate.update(self._gap_m, flex.t_s, cfg.gains.gap_rate_tau_s)
        flex_age = sample_age_s(t, flex.t_s if flex is not None else None)
        flex_fresh = is_fresh(flex_age, cfg.staleness.flex_max_age_s)
        gap = self._gap_m if flex_fresh else None

        veh = inputs.vehicle
        vehicle_age = sample_age_s(t, veh.t_s if veh is not None else None)
        vehicle_fresh = (
            veh is not None
            and veh.link_ok
            and is_fresh(vehicle_age, cfg.staleness.vehicle_max_age_s)
        )
        rov_speed: float | None = None
        rov_cmd: float | None = None
        if veh is not None and vehicle_fresh:
            rov_speed = _finite_or_none(veh.speed_m_s)
            rov_cmd = _finite_or_none(veh.speed_command_m_s)
            if rov_cmd is None:
                rov_cmd = rov_speed
        verdict = InputVerdict(
            feeder_age, flex_age, vehicle_age, feeder_fresh, flex_fresh, vehicle_fresh, problem
        )

        # 2. operator commands ----------------------------------------------------
        results = tuple(self._apply(c, t, verdict, gap is not None, ticks) for c in inputs.commands)

        # 3. release completion, stretched V-system, auto-release ---------------
        run = self._release
        if (
            self._mode == Mode.RELEASE
            and run is not None
            and ticks is not None
            and run.done(ticks, v_meas, cfg.release.done_speed_m_s)
        ):
            self._finish_release(length)
        # stretched = at the V's mechanical limit AND well above the mode's (unshaped) target
        ref_target = self._reference_target_gap_m(self._mode, rov_speed, rov_cmd)
        stretched = (
            gap is not None
            and gap >= cfg.release.stretched_gap_m
            and gap >= ref_target + cfg.release.stretched_margin_m
        )
        if not stretched:
            self._stretched_since_t_s = None
        elif self._stretched_since_t_s is None:
            self._stretched_since_t_s = t
        stretched_long = (
            self._stretched_since_t_s is not None
            and t - self._stretched_since_t_s >= cfg.release.stretched_time_s
        )
        auto_refused = ""
        if (
            stretched_long
            and cfg.release.auto_enabled
            and self._mode in AUTO_RELEASE_MODES
            and feeder_ok
            and not self._stall.latched
            and ticks is not None
        ):
            if length + cfg.release.length_m <= lim.max_length_m:
                self._start_release(
                    ticks, cfg.release.length_m, self._auto_release_speed_m_s(rov_speed), True
                )
                self._stretched_since_t_s = None
                stretched_long = False
            else:
                auto_refused = " (auto-release impossible: it would exceed the maximum length)"

        # 4. fail-safes, outer loop, inner loop --------------------------------------
        mode = self._mode
        target_gap = self._reference_target_gap_m(mode, rov_speed, rov_cmd)
        if mode == Mode.GAP and self._gap_override_m is None and cfg.gap.target_tau_s > 0.0:
            target_gap = self._shape_target(target_gap, gap, dt)

        failsafe = (
            self._stall.latched
            or not feeder_ok
            or (mode in GAP_MODES and gap is None)
            or (mode in VEHICLE_MODES and rov_cmd is None)
        )

        vmax = lim.max_line_speed_m_s
        if self._operator_max_speed_m_s is not None:
            vmax = min(vmax, self._operator_max_speed_m_s)
        lv = length_limit_verdict(
            length,
            lim.min_length_m,
            lim.max_length_m,
            lim.max_line_accel_m_s2,
            cfg.gains.approach_kp_1_s,
            mpt,
        )
        self._limit_override = False
        step = lim.max_line_accel_m_s2 * dt

        if failsafe:
            command = self._hold_now()
        elif mode in FREE_MODES:
            self._zero_since_t_s = None
            self._v_target = 0.0  # unpowered: no target speed
            if lv.at_max or (lv.at_min and v_meas < 0.0):
                command = self._hold_now()  # free-wheeling never passes the length limits
            elif self._disabled or self._braked or self._loop.pwm == 0.0:
                self._braked = False
                self._disabled = True
                self._loop.reset(0.0)
                command = _FREE
            else:
                pwm = self._loop.slew_to_zero(dt)
                if pwm == 0.0:
                    self._disabled = True
                    command = _FREE
                else:
                    command = FeederCommand(pwm=pwm, enable=True, brake=False)
        else:
            if mode in BRAKED_MODES:
                v_req = 0.0
            else:
                v_req = self._outer(
                    mode, t, length, gap, target_gap, rov_speed, rov_cmd, ticks, mpt
                )
            v_req = clamp(v_req, -vmax, vmax)
            limit_stop = (v_req > 0.0 and lv.at_max) or (v_req < 0.0 and lv.at_min)
            v_req = clamp(v_req, -lv.haulin_cap_m_s, lv.payout_cap_m_s)
            if limit_stop:
                command = self._hold_now()
            elif self._braked and (mode in BRAKED_MODES or v_req == 0.0):
                command = _HOLD
            else:
                if self._braked or self._disabled:
                    # leave the brake / free-wheel: start from the measured speed, PWM 0
                    self._braked = self._disabled = False
                    self._v_target = clamp(v_meas, -vmax, vmax)
                    self._loop.reset(0.0, self._v_target, v_meas)
                v_t = rate_limit(v_req, self._v_target, step)
                hi = min(vmax, lv.payout_cap_m_s)
                lo = -min(vmax, lv.haulin_cap_m_s)
                if v_t > hi or v_t < lo:
                    self._limit_override = True
                    v_t = clamp(v_t, lo, hi)
                self._v_target = v_t
                if mode in BRAKED_MODES and v_t == 0.0:
                    if self._zero_since_t_s is None:
                        self._zero_since_t_s = t
                    if (
                        abs(v_meas) <= lim.brake_speed_m_s
                        or t - self._zero_since_t_s >= lim.brake_after_s
                    ):
                        command = self._hold_now()
                    else:
                        command = FeederCommand(self._loop.update(v_t, v_meas, dt), True, False)
                else:
                    self._zero_since_t_s = None
                    command = FeederCommand(self._loop.update(v_t, v_meas, dt), True, False)

        # 5. status -------------------------------------------------------------
        alarms = self._alarms(
            t,
            mode,
            verdict,
            gap,
            lv.at_max,
            lv.at_min,
            stretched_long,
            auto_refused,
            rov_speed,
            target_gap,
        )
        run = self._release
        status = ControllerStatus(
            t_s=t,
            mode=self._mode,
            previous_mode=(
                run.return_mode
                if run is not None and self._mode == Mode.RELEASE
                else self._previous_mode
            ),
            failsafe=failsafe,
            gap_m=gap,
            target_gap_m=target_gap,
            length_m=length,
            target_length_m=self._target_length_m if self._mode == Mode.LENGTH else None,
            line_speed_m_s=v_meas,
            target_line_speed_m_s=self._v_target,
            pwm_command=command.pwm,
            rov_speed_m_s=rov_speed,
            rov_speed_source=(
                veh.speed_source if veh is not None and vehicle_fresh else SpeedSource.NONE
            ),
            depth_m=_finite_or_none(veh.depth_m) if veh is not None and vehicle_fresh else None,
            flex_counts=flex.counts if flex is not None and flex_fresh else None,
            flex_signal=self._flex_signal if flex_fresh else None,
            release_remaining_m=(
                run.remaining_m(ticks, mpt) if run is not None and ticks is not None else None
            ),
            ages=InputAges(flex_s=flex_age, feeder_s=feeder_age, vehicle_s=vehicle_age),
            alarms=alarms,
        )
        healthy = not failsafe and all(a.severity != Severity.CRITICAL for a in alarms)
        tension: float | None = None
        tc = cfg.tension
        if (
            tc.enabled
            and fb is not None
            and feeder_ok
            and command.enable
            and not command.brake
            and math.isfinite(fb.motor_current_a)
        ):
            tension = tension_estimate_n(
                fb.motor_current_a,
                v_meas,
                R,
                tc.torque_constant_n_m_a,
                tc.no_load_current_a,
                tc.friction_n,
            )
        tether = TetherStatus(
            t_s=t,
            length_m=length,
            line_speed_m_s=v_meas,
            gap_m=gap,
            tension_estimate_n=tension,
            healthy=healthy,
            mode=self._mode.value,
        )
        out = TickOutput(command, status, results, tether)
        self._last_output = out
        return out

    # ------------------------------------------------------------------ internals
    def _shape_target(self, model_target_m: float, gap: float | None, dt: float) -> float:
        """Gap mode: the model's target through a first-order low-pass (tau = target_tau_s),
        started from the measured gap on entering the mode (no step in the gap error)."""
        gc = self._cfg.gap
        if self._target_filt_m is None:
            start = gap if gap is not None else model_target_m
            self._target_filt_m = clamp(start, gc.min_target_gap_m, gc.max_target_gap_m)
        else:
            alpha = 1.0 - math.exp(-dt / gc.target_tau_s)
            self._target_filt_m += alpha * (model_target_m - self._target_filt_m)
        return self._target_filt_m

    def _reference_target_gap_m(
        self, mode: Mode, rov_speed: float | None, rov_cmd: float | None
    ) -> float:
        """The mode's target gap before reference shaping: the operator override (gap mode),
        the fixed PD target (gap_pd), else the steady-state model at the ROV speed (the speed
        command for hybrid), bounded; the fallback without a speed."""
        gc = self._cfg.gap
        if self._gap_override_m is not None and mode == Mode.GAP:
            return self._gap_override_m
        if mode == Mode.GAP_PD:
            return gc.gap_pd_target_m
        speed = rov_cmd if mode == Mode.HYBRID else rov_speed
        target, _ = model_target_gap_m(
            self._model, speed, gc.fallback_gap_m, gc.min_target_gap_m, gc.max_target_gap_m
        )
        return target

    def _auto_release_speed_m_s(self, rov_speed: float | None) -> float:
        """Auto-release speed: never slower than the line speed already targeted or than the
        ROV (plus a margin), else the release would not relieve a stretched V-system; at least
        ``release.speed_m_s``; bounded by the configured and operator line-speed limits."""
        rc = self._cfg.release
        speed = max(rc.speed_m_s, abs(self._v_target) + rc.auto_speed_margin_m_s)
        if rov_speed is not None:
            speed = max(speed, abs(rov_speed) + rc.auto_speed_margin_m_s)
        top = self._cfg.limits.max_line_speed_m_s
        if self._operator_max_speed_m_s is not None:
            top = min(top, self._operator_max_speed_m_s)
        return min(speed, top)

    def _hold_now(self) -> FeederCommand:
        """Brake now, PWM 0; the speed loop restarts from rest when the brake is released."""
        self._braked = True
        self._disabled = False
        self._zero_since_t_s = None
        self._v_target = 0.0
        self._loop.reset(0.0)
        return _HOLD

    def _outer(
        self,
        mode: Mode,
        t: float,
        length: float,
        gap: float | None,
        target_gap: float | None,
        rov_speed: float | None,
        rov_cmd: float | None,
        ticks: int | None,
        mpt: float,
    ) -> float:
        g = self._cfg.gains
        if mode == Mode.GAP and gap is not None and target_gap is not None:
            gc = self._cfg.gap
            still = rov_speed is not None and abs(rov_speed) < gc.still_speed_m_s
            return gap_speed_m_s(
                gap,
                target_gap,
                g.gap_kp_1_s,
                g.gap_feedforward,
                rov_speed,
                gc.still_payout_deadband_m if still else 0.0,
            )
        if mode == Mode.LENGTH:
            target = self._target_length_m if self._target_length_m is not None else length
            return length_speed_m_s(length, target, g.length_kp_1_s)
        if mode == Mode.RELEASE and self._release is not None and ticks is not None:
            return self._release.request_m_s(
                ticks, mpt, self._cfg.limits.max_line_accel_m_s2, g.approach_kp_1_s
            )
        if mode == Mode.ROV_SPEED and rov_cmd is not None:
            return rov_speed_speed_m_s(rov_cmd, g.rov_speed_gain)
        if mode == Mode.GAP_PD and gap is not None and target_gap is not None:
            return gap_pd_speed_m_s(
                gap, target_gap, self._gap_rate.rate_m_s, g.gap_pd_kp_1_s, g.gap_pd_kd
            )
        if mode == Mode.HYBRID and gap is not None and target_gap is not None:
            gc = self._cfg.gap
            active = self._hybrid.p_active(
                gap, target_gap, t, gc.hybrid_taut_margin_m, gc.hybrid_slack_time_s
            )
            return hybrid_speed_m_s(
                gap,
                target_gap,
                self._gap_rate.rate_m_s,
                rov_cmd if rov_cmd is not None else 0.0,
                active,
                g.hybrid_gap_kp_1_s,
                g.hybrid_gap_kd,
                g.hybrid_speed_kp,
            )
        return 0.0

    def _switch(self, mode: Mode) -> None:
        """Change mode; the inner loop keeps its state (bumpless), the outer loops restart."""
        if mode == self._mode:
            return
        if self._mode != Mode.RELEASE:
            self._previous_mode = self._mode
        self._mode = mode
        if mode != Mode.RELEASE:
            self._release = None
        self._gap_rate.reset()
        self._hybrid.reset()
        self._target_filt_m = None
        self._zero_since_t_s = None

    def _start_release(self, ticks: int, length_m: float, speed_m_s: float, auto: bool) -> None:
        return_mode = self._mode
        self._switch(Mode.RELEASE)
        self._previous_mode = return_mode
        self._release = ReleaseRun(
            ticks, length_m, speed_m_s, self._length.metres_per_tick, return_mode, auto
        )

    def _finish_release(self, length_m: float) -> None:
        run = self._release
        if run is None:
            return
        back = run.return_mode
        self._release = None
        self._mode = back
        self._previous_mode = Mode.RELEASE
        self._gap_rate.reset()
        self._hybrid.reset()
        self._target_filt_m = None
        if back == Mode.LENGTH:
            self._target_length_m = length_m  # keep the released cable

    def _apply(
        self, cmd: OperatorCommand, t: float, v: InputVerdict, gap_known: bool, ticks: int | None
    ) -> CommandResult:
        cfg = self._cfg
        st = cfg.staleness
        if isinstance(cmd, Stop):
            self._switch(Mode.HOLD)
            return CommandResult(cmd, True, "", t)
        if isinstance(cmd, SetMode):
            try:
                mode = Mode(cmd.mode)
            except ValueError:
                return CommandResult(cmd, False, f"unknown mode {cmd.mode!r}.", t)
            if mode == Mode.RELEASE:
                return self._release_command(
                    cmd, cfg.release.length_m, cfg.release.speed_m_s, t, v, ticks, clear_stall=True
                )
            reason = refusal_reason(
                mode, v, gap_known, st.feeder_max_age_s, st.flex_max_age_s, st.vehicle_max_age_s
            )
            if reason:
                return CommandResult(cmd, False, reason, t)
            target_length: float | None = None
            if mode == Mode.LENGTH:
                target_length = self._length.length_m
                if cmd.target_length_m is not None:
                    bad = self._length_target_problem(cmd.target_length_m)
                    if bad:
                        return CommandResult(cmd, False, bad, t)
                    target_length = float(cmd.target_length_m)
            self._stall.clear()
            self._switch(mode)
            if mode == Mode.LENGTH:
                self._target_length_m = target_length
            return CommandResult(cmd, True, "", t)
        if isinstance(cmd, SetTargets):
            return self._set_targets(cmd, t)
        if isinstance(cmd, Release):
            return self._release_command(
                cmd, cmd.length_m, cmd.speed_m_s, t, v, ticks, clear_stall=False
            )
        return CommandResult(cmd, False, f"unknown command {type(cmd).__name__}.", t)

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
        if cmd.gap_override_m is not None:
            self._gap_override_m = float(cmd.gap_override_m)
        if cmd.clear_gap_override:
            self._gap_override_m = None
        if cmd.target_length_m is not None:
            self._target_length_m = float(cmd.target_length_m)
        if cmd.max_line_speed_m_s is not None:
            self._operator_max_speed_m_s = float(cmd.max_line_speed_m_s)
        return CommandResult(cmd, True, "", t)

    def _release_command(
        self,
        cmd: OperatorCommand,
        length_m: float,
        speed_m_s: float,
        t: float,
        v: InputVerdict,
        ticks: int | None,
        clear_stall: bool,
    ) -> CommandResult:
        cfg = self._cfg
        lim = cfg.limits
        st = cfg.staleness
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
        if self._mode == Mode.RELEASE and self._release is not None:
            rem = (
                self._release.remaining_m(ticks, self._length.metres_per_tick)
                if ticks is not None
                else self._release.length_m
            )
            return CommandResult(
                cmd, False, f"a release is already in progress ({rem:.2f} m remaining).", t
            )
        reason = refusal_reason(
            Mode.RELEASE,
            v,
            True,
            st.feeder_max_age_s,
            st.flex_max_age_s,
            st.vehicle_max_age_s,
            stall_latched=self._stall.latched and not clear_stall,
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
        length = self._length.length_m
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
            self._stall.clear()
        speed = min(float(speed_m_s), cfg.release.max_speed_m_s)
        if self._operator_max_speed_m_s is not None:
            speed = min(speed, self._operator_max_speed_m_s)
        self._start_release(ticks, float(length_m), speed, False)
        return CommandResult(cmd, True, "", t)

    def _alarms(
        self,
        t: float,
        mode: Mode,
        v: InputVerdict,
        gap: float | None,
        at_max: bool,
        at_min: bool,
        stretched_long: bool,
        auto_refused: str,
        rov_speed: float | None,
        target_gap: float | None,
    ) -> tuple[Alarm, ...]:
        cfg = self._cfg
        st = cfg.staleness
        active: list[tuple[AlarmCode, Severity, str]] = []
        if not v.feeder_fresh:
            why = describe_age("feeder", v.feeder_age_s, st.feeder_max_age_s)
            active.append((AlarmCode.FEEDER_STALE, Severity.CRITICAL, f"Feeder held: {why}."))
        if v.feeder_problem is not None:
            active.append(
                (AlarmCode.FEEDER_FAULT, Severity.CRITICAL, f"Feeder held: {v.feeder_problem}.")
            )
        if self._stall.latched:
            active.append(
                (
                    AlarmCode.ENCODER_STALL,
                    Severity.CRITICAL,
                    f"Motor off: PWM of at least {cfg.stall.pwm:.2f} was applied for "
                    f"{cfg.stall.time_s:.2f} s without an encoder tick; send a mode "
                    f"command to clear.",
                )
            )
        if mode in GAP_MODES:
            if not v.flex_fresh:
                active.append(
                    (
                        AlarmCode.FLEX_STALE,
                        Severity.CRITICAL,
                        f"Feeder held ({mode.value} mode needs the gap): "
                        f"{describe_age('flex', v.flex_age_s, st.flex_max_age_s)}.",
                    )
                )
            elif gap is None:
                active.append(
                    (
                        AlarmCode.GAP_OUT_OF_RANGE,
                        Severity.CRITICAL,
                        f"Feeder held ({mode.value} mode needs the gap): the flex reading is "
                        f"invalid ({self._flex_reason or 'no gap'}).",
                    )
                )
        if v.flex_fresh and gap is not None and not self._gap_in_range:
            active.append(
                (
                    AlarmCode.GAP_OUT_OF_RANGE,
                    Severity.WARNING,
                    "The flex signal is outside the calibrated range (trimmed); the gap shown "
                    "is the range's end.",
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
            and rov_speed is None
            and not (mode == Mode.GAP and self._gap_override_m is not None)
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
        if at_max:
            active.append(
                (
                    AlarmCode.LENGTH_MAX,
                    Severity.WARNING,
                    f"Deployed length at the maximum {cfg.limits.max_length_m:.2f} m: "
                    f"no further payout.",
                )
            )
        if at_min:
            active.append(
                (
                    AlarmCode.LENGTH_MIN,
                    Severity.WARNING,
                    f"Deployed length at the minimum {cfg.limits.min_length_m:.2f} m: "
                    f"no further haul-in.",
                )
            )
        if stretched_long:
            active.append(
                (
                    AlarmCode.STRETCHED,
                    Severity.WARNING,
                    f"V-system stretched (gap >= {cfg.release.stretched_gap_m:.2f} m) for "
                    f"{cfg.release.stretched_time_s:.0f} s or more{auto_refused}.",
                )
            )
        codes = {code for code, _, _ in active}
        for code in list(self._alarm_since):
            if code not in codes:
                del self._alarm_since[code]
        out = []
        for code, sev, msg in active:
            since = self._alarm_since.setdefault(code, t)
            out.append(Alarm(code, sev, msg, since))
        return tuple(out)
