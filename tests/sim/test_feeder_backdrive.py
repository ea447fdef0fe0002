"""The unpowered feeder's back-drive resistance (hardware.sim.feeder, kernels): a free-wheeling
wheel resists with T_1c + Coulomb + viscous, so a taut cable pulls harder than T_1c alone."""

from __future__ import annotations

import numpy as np
import pytest

from controller.signals import RovSetpoint
from hardware.sim.feeder import FeederModel
from hardware.sim.params import FeederMotorParams
from hardware.sim.plant import Plant
from hardware.sim.scenario import section_3_3


def _pulled(motor: FeederMotorParams) -> Plant:
    s = section_3_3(feeder_initial="free", motor=motor)
    p = Plant(s, np.random.default_rng(0))
    p.advance_to(10.0)  # the initial V settles
    p.command_vehicle(RovSetpoint(0.8, 0.5, 0.0))
    p.advance_to(35.0)
    return p


def test_backdriven_feeder_resists_with_coulomb_plus_viscous() -> None:
    motor = FeederMotorParams(backdrive_coulomb_n=2.0, backdrive_viscous_n_s_m=5.0)
    p = _pulled(motor)
    t1c = section_3_3().vsystem.t1c_n
    v = p.feeder.line_speed_m_s
    assert v == pytest.approx(0.8, rel=0.1)  # paying out at the ROV's speed
    # steady line balance: T = T_1c + 2 N + 5 N.s/m * v  (0.03 + 2 + 4 = 6.03 N at 0.8 m/s)
    assert p.feeder.tension_n == pytest.approx(t1c + 2.0 + 5.0 * v, rel=0.1)


def test_without_backdrive_the_free_feeder_resists_with_t1c_only() -> None:
    p = _pulled(FeederMotorParams(backdrive_coulomb_n=0.0, backdrive_viscous_n_s_m=0.0))
    t1c = section_3_3().vsystem.t1c_n
    assert t1c <= p.feeder.tension_n < 2.0 * t1c


def test_backdrive_holds_a_slack_cable_and_is_validated() -> None:
    motor = FeederMotorParams()  # the defaults: 2 N + 5 N/(m/s)
    assert (motor.backdrive_coulomb_n, motor.backdrive_viscous_n_s_m) == (2.0, 5.0)
    s = section_3_3(feeder_initial="free", motor=motor)
    p = Plant(s, np.random.default_rng(0))
    p.advance_to(10.0)
    ticks = p.feeder.ticks
    p.advance_to(15.0)  # slack at rest: far below 2 N, the wheel does not move
    assert p.feeder.ticks == ticks
    with pytest.raises(ValueError, match="backdrive_coulomb_n"):
        FeederModel(s.feeder, motor, 0.03, backdrive_coulomb_n=-1.0)
    with pytest.raises(ValueError, match="backdrive_viscous_n_s_m"):
        FeederModel(s.feeder, motor, 0.03, backdrive_viscous_n_s_m=float("nan"))


def test_section_3_3_feeder_has_no_backdrive() -> None:
    m = section_3_3().motor
    assert m.backdrive_coulomb_n == 0.0 and m.backdrive_viscous_n_s_m == 0.0
