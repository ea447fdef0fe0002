"""Physical parameters of the tether, the V-system (two buoys + ballast) and the water.

Defaults are the paper's: Table 1 (Fathom Slim tether), Table 2 (buoy-ballast system) and the
Section 3.1 design (ell = 0.6 m, C_s = 1e-3 N.m/rad). All SI units. Frozen dataclasses: build a
variant with :func:`dataclasses.replace`.

Paper discrepancies, kept visible rather than hidden (see README "Paper discrepancies"):

* Buoy volume. eq. 3 with the Table 2 ballast (76 g, 25 mm sphere, so 9290 kg/m^3) and foam
  (288 kg/m^3) gives 47.6 cm^3; the Table 2 buoy size 29 x 29 x 47 mm is 39.5 cm^3; Section 3.1
  states "approx. 36 cm^3". Only the eq. 3 volume makes the V-system neutral, which Table 2
  states and which eqs. 8-14 assume (W_ballast = 2 W_buoy). tetherctl therefore uses the eq. 3
  volume by default (``BuoyParams.volume_m3 = None``) and reports the other two.
* Bending stiffness. The steady-state model's C_s is a joint stiffness in N.m/rad (1e-3, the
  Section 3.1 Simscape joints, 5 cm apart); Table 1 gives the tether's flexural rigidity
  EI = 5.7e-4 N.m^2 (per 5 cm joint that would be 1.1e-2 N.m/rad). The model uses C_s, the
  plant uses EI.
* Tether linear density. Table 1 gives 2e-3 kg/m, but a 4 mm cable displaces 1.26e-2 kg/m of
  water, so 2e-3 kg/m could not be the "neutrally buoyant" tether the paper describes. The plant
  defaults to exactly neutral (``net_weight_n_m = 0``).

Bounds are declared once, on the fields (annotated-types metadata): the V-system's are what a
simulated scenario accepts (hardware/sim), the feeder's what a real feeder can be (the core,
the rig file and the scenario check them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

from annotated_types import Interval

GRAVITY_M_S2 = 9.81

# What the feeder-board protocol can carry (docs/feeder-protocol.md); hardware/framing.py
# imports these, the configuration's bounds are declared with them.
TICKS_PER_REV_RANGE = (1, 1_000_000)  # TCCFG ticks_per_rev
RATE_HZ_RANGE = (1, 200)  # TCCFG rate_hz: the board reports at most 200 times a second
ENCODER_COUNT_MAX = 2**31 - 1  # TCFB encoder_ticks is an int32
# What a small feeder can be; the tunable limits of controller/config.py are declared with them.
LINE_SPEED_MAX_M_S = 5.0  # 3x the fastest small ROV (BlueROV2 about 1.5 m/s)
LINE_ACCEL_MAX_M_S2 = 20.0  # no-load speed in >= 60 ms
TETHER_LENGTH_MAX_M = 1000.0  # the longest tether a rig file or a scenario accepts

# The bounds of the feeder's facts (FeederParams; the rig file's [feeder] reuses them).
WheelRadius = Annotated[float, Interval(ge=0.005, le=0.5)]
TicksPerRev = Annotated[int, Interval(ge=TICKS_PER_REV_RANGE[0], le=TICKS_PER_REV_RANGE[1])]
FeederLineSpeed = Annotated[float, Interval(ge=0.01, le=LINE_SPEED_MAX_M_S)]
BoardCurrent = Annotated[float, Interval(gt=0.0, le=100.0)]
BoardSupply = Annotated[float, Interval(ge=0.0, le=100.0)]
# Bounds shared by fields of the V-system's records.
DragCoefficient = Annotated[float, Interval(ge=0.0, le=5.0)]
BodySize = Annotated[float, Interval(ge=1e-3, le=1.0)]
Stiffness = Annotated[float, Interval(ge=0.0, le=10.0)]


@dataclass(frozen=True, slots=True)
class WaterParams:
    density_kg_m3: Annotated[float, Interval(ge=900.0, le=1100.0)] = 1000.0
    # about 20 degC (Section 2.2)
    viscosity_pa_s: Annotated[float, Interval(ge=1e-4, le=1e-2)] = 1.0e-3
    gravity_m_s2: Annotated[float, Interval(ge=9.0, le=10.0)] = GRAVITY_M_S2


@dataclass(frozen=True, slots=True)
class TetherParams:
    """The neutrally buoyant tether (Table 1, Fathom Slim)."""

    diameter_m: Annotated[float, Interval(ge=1e-4, le=0.1)] = 0.004  # Table 1 radius 2e-3 m
    drag_coefficient: DragCoefficient = 1.8  # Table 1 (normal drag), also C_D^cable (eqs. 13-14)
    # small skin friction (plant only)
    tangential_drag_coefficient: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.01
    joint_stiffness_n_m_rad: Stiffness = 1.0e-3  # C_s of eqs. 13-17 (Section 3.1)
    flexural_rigidity_n_m2: Stiffness = 5.7e-4  # Table 1 "bending stiffness" EI (plant)
    bending_damping_n_m2_s: Stiffness = 2.9e-4  # Table 1 (approximate)
    # weight minus buoyancy per metre; 0 = neutral (plant)
    net_weight_n_m: Annotated[float, Interval(ge=-10.0, le=10.0)] = 0.0
    breaking_strength_n: Annotated[float, Interval(ge=1.0, le=1e6)] = 1520.0


@dataclass(frozen=True, slots=True)
class BuoyParams:
    """One of the two identical foam buoys (Table 2, LAST-A-FOAM R-3318)."""

    width_m: BodySize = 0.029
    depth_m: BodySize = 0.029
    length_m: BodySize = 0.047  # along the cable
    foam_density_kg_m3: Annotated[float, Interval(ge=1.0, le=999.0)] = 288.0
    drag_coefficient: DragCoefficient = 1.05  # cuboid (Section 2.2)
    # None: the eq. 3 volume that balances the ballast (the default, see module docstring)
    volume_m3: Annotated[float, Interval(ge=1e-7, le=0.1)] | None = None

    @property
    def box_volume_m3(self) -> float:
        """Volume of the Table 2 box, 29 x 29 x 47 mm (39.5 cm^3)."""
        return self.width_m * self.depth_m * self.length_m

    @property
    def characteristic_length_m(self) -> float:
        """L of eqs. 4 and 7: the buoy's side across the flow (29 mm)."""
        return self.width_m


@dataclass(frozen=True, slots=True)
class BallastParams:
    """The spherical ballast between the buoys (Table 2)."""

    mass_kg: Annotated[float, Interval(ge=1e-4, le=100.0)] = 0.076
    diameter_m: BodySize = 0.025
    drag_coefficient: DragCoefficient = 0.47  # sphere (Section 2.2)

    @property
    def volume_m3(self) -> float:
        return math.pi * self.diameter_m**3 / 6.0

    @property
    def density_kg_m3(self) -> float:
        return self.mass_kg / self.volume_m3


@dataclass(frozen=True, slots=True)
class VSystemParams:
    """The whole V-system design of Sections 2 and 3.1."""

    # ell: cable between ballast and each buoy (CB1, CB2)
    arm_length_m: Annotated[float, Interval(ge=0.05, le=5.0)] = 0.6
    # T_1c, constant feeder resistance (Section 3.3: ~0.03 N fits Vortex)
    t1c_n: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.03
    # dh, depth offset buoy B1 -> station end (T_1^d)
    depth_offset_m: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.5
    tether: TetherParams = field(default_factory=TetherParams)
    buoy: BuoyParams = field(default_factory=BuoyParams)
    ballast: BallastParams = field(default_factory=BallastParams)
    water: WaterParams = field(default_factory=WaterParams)


@dataclass(frozen=True, slots=True)
class FeederParams:
    """The surface feeder of Figure 14: a wheel of radius R driven by a DC motor, an encoder of
    N ticks per revolution, the tether on it. The paper gives neither R nor N; these are a small
    rig's. These are facts of the rig (its file or the simulated scenario), not tunables; the
    bounds are what a real feeder can be (docs/control.md, "Bounds")."""

    wheel_radius_m: WheelRadius = 0.04  # R
    ticks_per_rev: TicksPerRev = 2048  # N (512-line quadrature encoder, x4)
    max_line_speed_m_s: FeederLineSpeed = 1.2  # no-load line speed at full PWM
    max_line_accel_m_s2: Annotated[float, Interval(gt=0.0, le=LINE_ACCEL_MAX_M_S2)] = 2.0
    # the motor board's own limits (hardware/firmware/feeder_board: OVERCURRENT_MA,
    # UNDERVOLTAGE_MV): feedback beyond them is implausible, not data. The TCFB frame carries
    # at most +-100 A and 100 V.
    max_current_a: BoardCurrent = 8.0
    min_supply_v: BoardSupply = 10.5
    # the tether's usable length on the feeder: limits.max_length_m never exceeds it (the
    # experiments' 25 m tether, Section 4.1)
    tether_length_m: Annotated[float, Interval(gt=0.0, le=TETHER_LENGTH_MAX_M)] = 25.0
    # the board stops the motor when no command came for this long (its watchdog, CFG's
    # watchdog_ms: the protocol's 50..5000 ms): a tick later than this after the last one left
    # the feeder unsupervised, and the core latches it (issue 20, LOOP_STALLED)
    watchdog_s: Annotated[float, Interval(ge=0.05, le=5.0)] = 0.25

    @property
    def metres_per_tick(self) -> float:
        return 2.0 * math.pi * self.wheel_radius_m / self.ticks_per_rev
