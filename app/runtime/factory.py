"""`build_sim_runtime()`: the simulated plant wired to the core and the runtime in one call.

PlantScenario -> Plant (seeded) -> SimRig and its SimControls; GapSpeedTable (the steady-state
model of Section 2.3, tabulated once per V-system design and cached); FlexChain with the default
calibration (Section 4.1); FeederController (Figure 14); Runtime. Used by ``tetherctl demo``, the
evaluation and the tests. On a real-time clock the plant's numba kernels are compiled (or loaded
from numba's cache) before the Runtime exists (:func:`warm_up_plant`), so the first ticks are
not late.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from app.runtime.clock import Clock, LockstepClock, RealTimeClock
from app.runtime.length_store import FILE_NAME as LENGTH_FILE
from app.runtime.length_store import LengthStore
from app.runtime.process import ProcessRuntime
from app.runtime.runtime import Runtime, SimParts
from app.runtime.sim import ShiftedRig, SimControls
from controller.commands import CommandResult, Mode, OperatorCommand, Stop
from controller.config import ControllerConfig
from controller.length import CarriedLength
from controller.params import VSystemParams
from controller.sensing import FlexChain, FlexChainConfig
from controller.step import FeederController
from controller.vsystem import GapSpeedTable
from hardware.config import HardwareConfig
from hardware.interfaces import Rig
from hardware.sim import scenario as scenarios
from hardware.sim.params import UsvParams
from hardware.sim.plant import Plant
from hardware.sim.rig import SimRig
from hardware.sim.scenario import PlantScenario
from hardware.unconfigured import UnconfiguredRig

log = logging.getLogger(__name__)


@functools.lru_cache(maxsize=8)
def gap_table_for(vsystem: VSystemParams) -> GapSpeedTable:
    """The steady-state gap/speed table of a V-system design (about 0.5 s; cached)."""
    return GapSpeedTable.from_model(vsystem)


def default_scenario(**changes: Any) -> PlantScenario:
    """The evaluation scenario (25 m tether, ROV 6 m out) with the dynamic BlueROV2 model."""
    return scenarios.evaluation(**({"vehicle": "rov"} | changes))


DEMO_START_LENGTH_M = 9.0  # the demo starts a few metres of slack out, well below the maximum


def demo_scenario(*, with_usv: bool = False, **changes: Any) -> PlantScenario:
    """The console's demo: :func:`default_scenario` with 9 m deployed (ROV 6 m out), so the
    pilot starts with room to pay out and no length alarm; ``with_usv``: the feeder rides the
    simulated USV (its default hull, calm water; issue 14)."""
    base: dict[str, Any] = {"deployed_length_m": DEMO_START_LENGTH_M}
    if with_usv:
        base["usv"] = UsvParams()
    return default_scenario(**(base | changes))


def controller_config_for(
    scenario: PlantScenario, loop_hz: float, config: ControllerConfig | None = None
) -> ControllerConfig:
    """The controller's configuration matched to the plant: same feeder (R, N), the deployed
    length at start, the loop rate."""
    base = config if config is not None else ControllerConfig()
    return dataclasses.replace(
        base,
        loop_hz=loop_hz,
        initial_length_m=scenario.deployed_length_m,
        feeder=scenario.feeder,
    )


def warm_up_plant(plant: Plant, steps: int = 3, dt_s: float = 0.04) -> float:
    """Step a throwaway copy of ``plant`` so that numba compiles (or loads from its cache) the
    kernels the plant calls, before any clock starts; the plant itself is untouched. Returns
    the seconds it took (a cold numba cache: tens of seconds; a warm one: tens of ms)."""
    t0 = time.perf_counter()
    scratch = copy.deepcopy(plant)
    for _ in range(steps):
        scratch.advance_to(scratch.t_s + dt_s)
        scratch.snapshot()
    return time.perf_counter() - t0


def build_sim_runtime(
    *,
    scenario: PlantScenario | None = None,
    seed: int = 0,
    loop_hz: float = 25.0,
    clock: Clock | None = None,
    lockstep: bool = False,
    config: ControllerConfig | None = None,
    initial_mode: Mode = Mode.HOLD,
    gap_table: GapSpeedTable | None = None,
    flex: FlexChainConfig | None = None,
    plant_snapshots: bool = True,
    stats_window: int = 2048,
    rt_priority: int = 0,
) -> Runtime:
    """A Runtime over the simulated plant.

    ``clock`` wins over ``lockstep`` (True: :class:`LockstepClock`, False: real time). The
    controller's configuration is matched to the scenario (:func:`controller_config_for`).
    On a real-time clock the plant's kernels are compiled first (:func:`warm_up_plant`).
    """
    s = scenario if scenario is not None else default_scenario()
    plant = Plant(s, np.random.default_rng(seed))
    rig = ShiftedRig(SimRig(plant))
    table = gap_table if gap_table is not None else gap_table_for(s.vsystem)
    if flex is None:  # the chain matched to the plant's sensor model (default calibration)
        sensor = plant.flex
        flex = sensor.params.chain_config() if sensor is not None else FlexChainConfig()
    chain_config = flex
    controller = FeederController(
        controller_config_for(s, loop_hz, config), table, FlexChain(chain_config), initial_mode
    )
    if clock is None:
        clock = LockstepClock() if lockstep else RealTimeClock()
    if not clock.lockstep:
        took_s = warm_up_plant(plant, dt_s=1.0 / loop_hz)
        log.info("plant kernels ready in %.2f s (numba compile or cache load)", took_s)

    def restart() -> SimParts:
        """POST /sim/reset: the plant rebuilt from the scenario (same seed: a fresh start), a
        fresh core in hold, no trajectory, no current."""
        fresh = Plant(s, np.random.default_rng(seed))
        new_rig = ShiftedRig(SimRig(fresh))

        def make_controller(running: ControllerConfig) -> FeederController:
            return FeederController(running, table, FlexChain(chain_config), Mode.HOLD)

        return new_rig, SimControls(new_rig, plant_view=fresh.snapshot), make_controller

    return Runtime(
        rig,
        controller,
        loop_hz,
        clock,
        sim=SimControls(rig, plant_view=plant.snapshot),
        plant_snapshots=plant_snapshots,
        stats_window=stats_window,
        rt_priority=rt_priority,
        sim_restart=restart,
    )


@dataclasses.dataclass(frozen=True)
class SimRecipe:
    """:func:`build_sim_runtime`'s arguments on a real-time clock (``spin_s``), picklable: the
    runtime process builds the runtime from it (:func:`spawn_sim_runtime`)."""

    scenario: PlantScenario | None = None
    seed: int = 0
    loop_hz: float = 25.0
    spin_s: float = 0.0
    config: ControllerConfig | None = None
    initial_mode: Mode = Mode.HOLD
    gap_table: GapSpeedTable | None = None
    flex: FlexChainConfig | None = None
    plant_snapshots: bool = True
    stats_window: int = 2048
    rt_priority: int = 0

    def clock(self) -> Clock:
        return RealTimeClock(spin_s=self.spin_s)

    def __call__(self) -> Runtime:
        return build_sim_runtime(
            scenario=self.scenario,
            seed=self.seed,
            loop_hz=self.loop_hz,
            clock=self.clock(),
            config=self.config,
            initial_mode=self.initial_mode,
            gap_table=self.gap_table,
            flex=self.flex,
            plant_snapshots=self.plant_snapshots,
            stats_window=self.stats_window,
            rt_priority=self.rt_priority,
        )


def spawn_sim_runtime(**recipe: Any) -> ProcessRuntime:
    """The simulated plant's runtime in a process of its own (docs/runtime.md, "Isolation"):
    the keyword arguments of :class:`SimRecipe`. Returns once the plant is built and its kernels
    compiled; ``start()`` starts the clock."""
    return ProcessRuntime(SimRecipe(**recipe))


def flex_chain_config_for(rig: HardwareConfig) -> FlexChainConfig:
    """The Section 4.1 chain of a rig: its ADC, divider, centring and calibration file."""
    from hardware.hw_rig import load_flex_calibration

    chain = FlexChainConfig(
        adc_max=rig.flex.adc_max,
        supply_v=rig.flex.supply_v,
        divider_resistance_ohm=rig.flex.divider_resistance_ohm,
        reference_resistance_ohm=rig.flex.reference_resistance_ohm,
    )
    if rig.flex.calibration is not None:
        chain = dataclasses.replace(chain, calibration=load_flex_calibration(rig.flex.calibration))
    return chain


def hardware_controller_for(
    rig: HardwareConfig, carried: CarriedLength | None = None
) -> FeederController:
    """The pure core matched to a hardware rig: feeder R and N, loop rate, initial length,
    length and speed limits, and the flex calibration of the rig file; ``carried``: the length
    the last run left (:class:`~app.runtime.length_store.LengthStore`), doubted."""
    from hardware.hw_rig import feeder_params

    base = ControllerConfig()
    config = dataclasses.replace(
        base,
        loop_hz=rig.controller.loop_hz,
        initial_length_m=rig.controller.initial_length_m,
        # the rig file's max_length_m is the tether's usable length: a fact of the feeder
        feeder=dataclasses.replace(feeder_params(rig), tether_length_m=rig.controller.max_length_m),
        limits=dataclasses.replace(
            base.limits,
            min_length_m=rig.controller.min_length_m,
            max_length_m=rig.controller.max_length_m,
            max_line_speed_m_s=min(base.limits.max_line_speed_m_s, rig.feeder.max_line_speed_m_s),
        ),
    )
    return FeederController(
        config,
        gap_table_for(VSystemParams()),
        FlexChain(flex_chain_config_for(rig)),
        Mode(rig.controller.initial_mode),
        carried=carried,
    )


def build_hardware_parts(
    rig_config: HardwareConfig | str | Path,
    clock: Callable[[], float] = time.monotonic,
    lengths: LengthStore | None = None,
) -> tuple[Rig, FeederController, float]:
    """(rig, controller, loop_hz) of a hardware rig file, for :class:`Runtime`; with
    ``lengths`` the core starts from the length the last run saved there, doubted."""
    from hardware.config import load_config
    from hardware.hw_rig import build_hardware_rig

    cfg = rig_config if isinstance(rig_config, HardwareConfig) else load_config(rig_config)
    ctl = cfg.controller
    carried = None if lengths is None else lengths.carried(ctl.initial_length_m, ctl.max_length_m)
    controller = hardware_controller_for(cfg, carried)
    return build_hardware_rig(cfg, clock), controller, ctl.loop_hz


def build_hardware_runtime(
    rig_config: str | Path,
    *,
    loop_hz: float | None = None,
    clock: Clock | None = None,
    rt_priority: int = 0,
    data_dir: str | Path | None = None,
) -> Runtime:
    """A Runtime over the real drivers described by a rig TOML file (serial feeder board,
    ArduSub over MAVLink, flex sensor via the ROV or its own serial port), on the real-time
    clock. pyserial and pymavlink are imported only when the rig opens. ``rt_priority`` > 0:
    the loop thread under SCHED_FIFO (see :class:`Runtime`). ``data_dir``: the deployed length
    is kept there across restarts (:class:`~app.runtime.length_store.LengthStore`)."""
    lengths = None if data_dir is None else LengthStore(Path(data_dir) / LENGTH_FILE)
    rig, controller, config_hz = build_hardware_parts(rig_config, lengths=lengths)
    hz = loop_hz if loop_hz is not None else config_hz
    clock = clock if clock is not None else RealTimeClock()
    runtime = Runtime(rig, controller, hz, clock, rt_priority=rt_priority)
    if lengths is not None:
        lengths.start()
        runtime.add_observer(lengths.observe)
        runtime.add_closer(lengths.close)
    return runtime


@dataclasses.dataclass(frozen=True)
class HardwareRecipe:
    """:func:`build_hardware_runtime`'s arguments, picklable (:func:`spawn_hardware_runtime`)."""

    rig_config: str
    loop_hz: float | None = None
    spin_s: float = 0.0
    rt_priority: int = 0
    data_dir: str | None = None

    def __call__(self) -> Runtime:
        return build_hardware_runtime(
            self.rig_config,
            loop_hz=self.loop_hz,
            clock=RealTimeClock(spin_s=self.spin_s),
            rt_priority=self.rt_priority,
            data_dir=self.data_dir,
        )


def spawn_hardware_runtime(
    rig_config: str | Path,
    *,
    loop_hz: float | None = None,
    spin_s: float = 0.0,
    rt_priority: int = 0,
    data_dir: str | Path | None = None,
) -> ProcessRuntime:
    """A hardware rig's runtime in a process of its own: the drivers are opened there (the
    serial port and the MAVLink socket belong to that process)."""
    recipe = HardwareRecipe(
        str(rig_config),
        loop_hz=loop_hz,
        spin_s=spin_s,
        rt_priority=rt_priority,
        data_dir=None if data_dir is None else str(data_dir),
    )
    return ProcessRuntime(recipe)


class UnconfiguredRuntime(Runtime):
    """The runtime of a console whose hardware is not configured yet (the BlueOS image before
    its rig file exists): it ticks over :class:`hardware.unconfigured.UnconfiguredRig` (the core
    holds: no input ever arrives) and refuses every command but STOP with
    :attr:`setup_required`, the one line that says what to do."""

    def __init__(
        self, rig: UnconfiguredRig, controller: FeederController, loop_hz: float, clock: Clock
    ) -> None:
        super().__init__(rig, controller, loop_hz, clock)
        self.setup_required = rig.hint

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        if not isinstance(command, Stop):
            t_s = self._latest.t_s if self._latest is not None else 0.0
            return CommandResult(command, False, self.setup_required, t_s)
        return await super().submit(command, timeout_s)


def build_unconfigured_runtime(
    rig_config: Path | None, *, loop_hz: float = 25.0, clock: Clock | None = None
) -> UnconfiguredRuntime:
    """ "No hardware configured": the console starts, says so, and commands nothing."""
    rig = UnconfiguredRig(rig_config)
    controller = FeederController(
        ControllerConfig(loop_hz=loop_hz),
        gap_table_for(VSystemParams()),
        FlexChain(FlexChainConfig()),
        Mode.HOLD,
    )
    return UnconfiguredRuntime(
        rig, controller, loop_hz, clock if clock is not None else RealTimeClock()
    )
