"""The pure tick of the feeder controller: measurements and operator commands in, one
FeederCommand and a status out (Figure 14, Sections 3.5, 4.2 and 4.3; docs/control.md).

``FeederController.tick(inputs)`` runs seven named phases, each handing a small frozen record
to the next (as ros2_controllers' ``update_and_write_commands``), over owners that each keep
their own state and expose one call (as diff_drive_controller's ``odometry_.update()``):

1. measure (controller.measure, :class:`Measurements`): :class:`FeederMonitor` judges the
   feeder sample (implausible feedback, the encoder stall, the length), :class:`GapTracker`
   runs the flex chain on each new sample; input ages and verdicts;
2. apply commands: each operator command answered by a CommandResult (refusals carry one
   clear sentence; the mode table says what a mode needs);
3. supervise release (controller.release, :class:`ReleaseWatch`): a finished release ends,
   a V-system stretched for ``release.stretched_time_s`` starts an auto-release;
4. target (controller.targets, :class:`Targets`): the mode's target gap (shaped in gap mode),
   the fail-safe verdict, the outer loop's request, the speed bound and the length caps; in gap
   mode the grace without a usable gap and the tension guard;
5. drive (controller.drive): hold, free-wheel, or acceleration limit -> PI speed loop -> PWM;
6. the USV (controller.usv): ``usv_follow``'s target, when the feeder rides on one;
7. report: status, alarms (controller.alarms) and the TetherStatus for the vehicle link.

Every rule that depends on the mode reads one table, controller.mode_table.

Deterministic: the same inputs give the same outputs. No clock, no I/O; dt is the difference of
consecutive ``t_s`` (the first tick uses 1 / loop_hz), bounded to [0, 1] s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.alarms import AlarmFacts, AlarmLatch, active_alarms
from controller.commands import (
    CommandResult,
    ControllerStatus,
    Mode,
    OperatorCommand,
    ReferenceLength,
    Release,
    SetMode,
    SetTargets,
    SetUsvFollow,
    Stop,
)
from controller.config import ControllerConfig
from controller.drive import FeederDrive
from controller.faults import FaultLatch, hardware_faults
from controller.feeder import clamp
from controller.length import CarriedLength, reference_refusal
from controller.measure import (
    FeederMonitor,
    FeederObservation,
    GapReading,
    GapSensor,
    GapTracker,
    Measurements,
    measurements,
)
from controller.mode_table import Drive, Need, Outer, spec
from controller.modes import HybridGate, ReleaseRun, TargetGapModel
from controller.motion import MotionCheck
from controller.release import (
    ReleaseSupervisor,
    ReleaseWatch,
)
from controller.report import ModeReport, controller_status, tether_status
from controller.safety import refusal_reason
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    TetherStatus,
    UsvTelemetry,
    VehicleTelemetry,
)
from controller.targets import (
    FlexGrace,
    FlexGraceBudget,
    GapShaper,
    OperatorTargets,
    Targets,
    length_target_problem,
    outer_request_m_s,
    reference_target_gap_m,
    tension_extra_m_s,
)
from controller.usv import NO_USV, UsvDecision, UsvFollower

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


class FeederController:
    """The feeder control scheme of Figure 14 plus the comparison modes (Sections 3.5, 4.3):
    composes the owners of the core's state and runs the tick's phases over them."""

    def __init__(
        self,
        config: ControllerConfig,
        target_gap: TargetGapModel,
        gap_sensor: GapSensor,
        initial_mode: Mode = Mode.HOLD,
        carried: CarriedLength | None = None,
    ) -> None:
        """``carried``: the length the last run left (doubted until a person proves it); else
        ``config.initial_length_m`` is the length at the first encoder sample."""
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
        self._feeder = FeederMonitor(config, carried)
        self._gap = GapTracker()
        self._targets = OperatorTargets()
        self._shaper = GapShaper()
        self._hybrid = HybridGate()
        self._grace = FlexGraceBudget()
        self._drive = FeederDrive(config)
        self._release = ReleaseSupervisor()
        self._alarms = AlarmLatch()
        self._faults = FaultLatch()
        self._motion = MotionCheck()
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
        return self._drive.loop.integral_m

    @property
    def limit_override(self) -> bool:
        """True when the last tick's target speed was cut by a length limit or a speed bound
        faster than the acceleration limit allows (safety over smoothness)."""
        return self._drive.limit_override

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
        self._feeder.length.reconfigure(self._cfg, config)
        self._drive.reconfigure(config)
        self._release.reconfigure(config)
        self._targets.reconfigure(config)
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
        command = self._drive.command(m, targets, self._cfg)
        # 6. the USV: usv_follow's target
        usv = (
            self._usv.update(m.t_s, inputs.usv, inputs.vehicle)
            if inputs.usv is not None or self._usv.enabled
            else NO_USV
        )
        # 7. report: status, alarms, the TetherStatus for the vehicle
        return self._report(m, targets, watch, command, results, usv)

    # ------------------------------------------------------------------ 1. measure
    def _measure(self, inputs: TickInputs) -> Measurements:
        """The feeder first (a stall latched here switches to hold before the commands), then
        the flex chain, then the record."""
        cfg = self._cfg
        t = inputs.t_s
        last = self._last_t_s
        dt = cfg.dt_s if last is None else clamp(t - last, 0.0, _MAX_DT_S)
        gap_s = 0.0 if last is None else t - last
        self._last_t_s = t
        self._feeder.length.begin(t)
        fb = inputs.feeder
        observed = self._feeder.observe(fb, cfg) if fb is not None else FeederObservation()
        if observed.rebased_by_ticks is not None and self._release.run is not None:
            self._release.run.shift(observed.rebased_by_ticks)
        if observed.stall_latched:
            self._switch(Mode.HOLD)
        if inputs.flex is not None:
            self._gap.observe(inputs.flex, self._sensor, cfg.gains.gap_rate_tau_s)
        drive = self._drive
        m = measurements(
            t,
            dt,
            fb,
            inputs.flex,
            inputs.vehicle,
            inputs.usv,
            observed,
            self._feeder,
            self._gap,
            drive.motor_powered,
            self._usv,
            cfg,
        )
        # what the core believes of the feeder, proven: a fault latches it in hold
        # judged while the board drives the motor the way the speed loop's target goes
        target = drive.line_speed_m_s
        driven = drive.motor_powered and not drive.drag.yielding and m.feeder_ok
        # a wheel that does not turn at all under a driven motor is the stall detector's
        driven = driven and m.pwm_applied * target > 0.0 and not self._feeder.stall.timing
        motion = self._motion.update(t, target, m.line_speed_m_s, driven, cfg.motion)
        powered = spec(self._mode).powered
        faults = hardware_faults(
            m.verdict,
            observed.restarted,
            observed.jumped,
            motion,
            powered,
            self._feeder.seen_fresh,
            gap_s,
            cfg,
        )
        self._feeder.seen_fresh = self._feeder.seen_fresh or m.verdict.feeder_fresh
        new = [self._faults.record(code, why, t) for code, why in faults]
        if any(new) and powered:
            self._switch(Mode.HOLD)
        return m

    # ------------------------------------------------------------------ 2. apply commands
    def _apply(self, cmd: OperatorCommand, m: Measurements) -> CommandResult:
        t = m.t_s
        if isinstance(cmd, Stop):  # STOP holds everything tetherctl moves: the USV too
            self._switch(Mode.HOLD)
            self._usv.set_enabled(False)
            return CommandResult(cmd, True, "", t)
        if isinstance(cmd, SetUsvFollow):  # on only when the USV can follow now
            why = self._usv.refusal(cmd.enabled, m.t_s, m.usv, m.vehicle)
            if not why:
                self._usv.set_enabled(cmd.enabled)
            return CommandResult(cmd, not why, why, t)
        if isinstance(cmd, SetMode):
            return self._set_mode(cmd, m)
        if isinstance(cmd, SetTargets):
            reason = self._targets.refusal(cmd, self._mode, self._cfg)
            if not reason:
                self._targets.apply(cmd)
            return CommandResult(cmd, not reason, reason, t)
        if isinstance(cmd, Release):
            return self._release_command(cmd, cmd.length_m, cmd.speed_m_s, m, clear_stall=False)
        if isinstance(cmd, ReferenceLength):
            return self._reference(cmd, m)
        return CommandResult(cmd, False, f"unknown command {type(cmd).__name__}.", t)

    def _set_mode(self, cmd: SetMode, m: Measurements) -> CommandResult:
        cfg, t = self._cfg, m.t_s
        try:
            mode = Mode(cmd.mode)
        except ValueError:
            return CommandResult(cmd, False, f"unknown mode {cmd.mode!r}.", t)
        if spec(mode).outer is Outer.RELEASE:
            rc = cfg.release
            return self._release_command(cmd, rc.length_m, rc.speed_m_s, m, clear_stall=True)
        st = cfg.staleness
        reason = refusal_reason(
            mode,
            m.verdict,
            m.gap_m is not None,
            st.feeder_max_age_s,
            st.flex_max_age_s,
            st.vehicle_max_age_s,
            length_doubt=self._feeder.length.doubt_reason,
        )
        if reason:
            return CommandResult(cmd, False, reason, t)
        length_mode = spec(mode).outer is Outer.LENGTH
        target_length = cmd.target_length_m if cmd.target_length_m is not None else self.length_m
        bad = length_target_problem(target_length, cfg.limits) if length_mode else ""
        if bad and cmd.target_length_m is not None:
            return CommandResult(cmd, False, bad, t)
        self._feeder.stall.clear()
        self._faults.rearm()  # a person re-selected a mode
        self._switch(mode)
        if length_mode:
            self._targets.length_m = float(target_length)
        return CommandResult(cmd, True, "", t)

    def _reference(self, cmd: ReferenceLength, m: Measurements) -> CommandResult:
        """The operator proves the length: confirms the one shown, or gives the one at a mark."""
        s = spec(self._mode)
        why = reference_refusal(
            cmd.length_m, s.length is Need.REQUIRED, self._mode.value, self._cfg.feeder
        )
        given = cmd.length_m
        if not why and given is None:
            self._feeder.length.confirm()
        elif not why and given is not None:
            self._feeder.length.reference(float(given))
        return CommandResult(cmd, not why, why, m.t_s)

    def _release_command(
        self,
        cmd: OperatorCommand,
        length_m: float,
        speed_m_s: float,
        m: Measurements,
        clear_stall: bool,
    ) -> CommandResult:
        latched = "" if clear_stall else "; ".join(f.message for f in self._faults.faults)
        stall = self._feeder.stall.latched and not clear_stall
        ops = self._targets.max_line_speed_m_s
        why, speed = self._release.command(
            length_m, speed_m_s, m, self._mode, self._feeder.length, stall, latched, ops, self._cfg
        )
        if why or m.ticks is None:
            return CommandResult(cmd, False, why, m.t_s)
        if clear_stall:  # a mode selection: it re-arms
            self._feeder.stall.clear()
            self._faults.rearm()
        self._start_release(m.ticks, float(length_m), speed, False)
        return CommandResult(cmd, True, "", m.t_s)

    # ------------------------------------------------------------------ 3. supervise release
    def _supervise_release(self, m: Measurements) -> ReleaseWatch:
        """End a release that reached its count; start an auto-release when the V-system has
        been stretched long enough (the modes the table marks, Section 4.2)."""
        cfg = self._cfg
        if self._mode == Mode.RELEASE and self._release.done(m, cfg):
            self._finish_release(m.length_m)
        mode = self._mode
        ref = reference_target_gap_m(mode, m, self._targets.gap_override_m, self._model, cfg.gap)
        able = m.feeder_ok and not self._feeder.stall.latched and self._feeder.length.certain
        watch, speed = self._release.auto(
            m, mode, ref, able, self._drive.line_speed_m_s, self._targets.max_line_speed_m_s, cfg
        )
        if speed is not None and m.ticks is not None:
            self._start_release(m.ticks, cfg.release.length_m, speed, True)
        return watch

    # ------------------------------------------------------------------ 4. target
    def _target(self, m: Measurements, watch: ReleaseWatch) -> Targets:
        """The mode's target gap (shaped in gap mode), the fail-safe verdict, the outer loop's
        request and the limits it will be bounded by."""
        cfg, lim, mode = self._cfg, self._cfg.limits, self._mode
        s = spec(mode)
        gap = m.gap_m
        ts = self._targets
        # the model is a function of the speed alone: reuse phase 3's target unless a release
        # started or ended there (the model costs a table interpolation)
        target_gap = (
            watch.reference_gap_m
            if watch.mode == mode
            else reference_target_gap_m(mode, m, ts.gap_override_m, self._model, cfg.gap)
        )
        if s.outer is Outer.GAP and ts.gap_override_m is None and cfg.gap.target_tau_s > 0:
            target_gap = self._shaper.shape(target_gap, gap, m.dt_s, cfg.gap)
        usable = m.feeder_ok and not self._feeder.stall.latched
        grace = self._grace.verdict(mode, m, usable, self._drive.drag.yielding, cfg.gap)
        on_grace = grace is not None and grace.active
        failsafe = (
            not usable
            or bool(self._faults)  # a latched hardware fault: held at once, until re-armed
            or (s.gap is Need.REQUIRED and gap is None and not on_grace)
            or (s.vehicle is Need.REQUIRED and m.rov_command_m_s is None)
        )
        limits = self._feeder.length.limit_verdict(cfg)
        # the outer loops run only when they drive the motor (the hybrid gate keeps time)
        powered = not failsafe and s.drive is Drive.POWERED
        request = (
            outer_request_m_s(
                mode,
                m,
                target_gap,
                ts.length_m,
                self._release.run,
                self._gap.rate.rate_m_s,
                self._hybrid,
                self._feeder.length.metres_per_tick,
                cfg,
            )
            if powered
            else 0.0
        )
        extra = 0.0
        if powered and s.outer is Outer.GAP:
            # the tension guard: the flex cannot say how stretched the V is beyond its range
            # (trimmed at the high end), or says nothing (on the grace); the tension can
            trimmed_high = gap is not None and not m.flex_in_range and gap > target_gap
            if trimmed_high or gap is None:
                extra = tension_extra_m_s(m.tension_n, cfg)
        vmax = ts.max_speed_m_s(lim)
        return Targets(mode, target_gap, failsafe, request + extra, vmax, limits, grace, extra)

    # ------------------------------------------------------------------ 7. report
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
        facts = AlarmFacts(
            m,
            tg,
            watch,
            usv,
            self._drive.drag.verdict,
            self._feeder.stall.latched,
            self._targets.gap_override_m is not None,
            self._faults.faults,
            self._feeder.length.doubt,
        )
        alarms = self._alarms.stamp(active_alarms(facts, self._cfg), m.t_s)
        run = self._release.run
        previous = run.return_mode if run is not None and self._mode == Mode.RELEASE else None
        state = ModeReport.of(
            self._mode,
            previous or self._previous_mode,
            self._targets,
            self._drive.line_speed_m_s,
            self._release.remaining_m(m.ticks, self._feeder.length.metres_per_tick),
            self._feeder.length.certain,
            bool(self._faults),
        )
        status = controller_status(m, tg, state, command, alarms, usv)
        tether = tether_status(m, tg, self._mode, command, alarms)
        return TickOutput(command, status, results, tether, usv)

    # ------------------------------------------------------------------ mode changes
    def _enter(self, mode: Mode, previous: Mode | None) -> None:
        """The mode changes: the inner loop keeps its state (bumpless), the outer loops (the
        gap's derivative, the hybrid gate, the shaped target, the brake timer) restart."""
        self._previous_mode = previous
        self._mode = mode
        if spec(mode).outer is not Outer.RELEASE:
            self._release.run = None
        self._gap.rate.reset()
        self._hybrid.reset()
        self._shaper.reset()
        self._drive.mode_changed()

    def _switch(self, mode: Mode) -> None:
        """Change mode (if it changes); a release remembers the mode it returns to."""
        if mode == self._mode:
            return
        previous = self._previous_mode if self._mode == Mode.RELEASE else self._mode
        self._enter(mode, previous)

    def _start_release(self, ticks: int, length_m: float, speed_m_s: float, auto: bool) -> None:
        return_mode = self._mode
        self._switch(Mode.RELEASE)
        self._previous_mode = return_mode
        mpt = self._feeder.length.metres_per_tick
        self._release.run = ReleaseRun(ticks, length_m, speed_m_s, mpt, return_mode, auto)

    def _finish_release(self, length_m: float) -> None:
        run = self._release.run
        if run is None:
            return
        back = run.return_mode
        self._enter(back, Mode.RELEASE)
        if spec(back).outer is Outer.LENGTH:
            self._targets.length_m = length_m  # keep the released cable
