"""The simulated surface feeder (Figure 14): DC motor on a wheel of radius R with an encoder of
N ticks per revolution, a constant resisting force T_1c, bounded PWM, a brake and a free-wheel
("unpowered") state. The line dynamics are integrated inside the tether kernel (the wheel is
one more degree of freedom of the first distance constraint, see hardware.sim.kernels); this
class holds the command, the encoder and produces :class:`FeederFeedback` samples.

Unpowered (``enable=False``) the wheel back-drives the gearbox and the motor, which resist
with ``backdrive_coulomb_n + backdrive_viscous_n_s_m * |v|`` on top of T_1c (Section 4.3's
"feeder not powered"). Both default to 0: the free feeder of the Section 3.3 simulation,
which resists with T_1c alone (the steady-state model's assumption)."""

from __future__ import annotations

import math

import numpy as np

from controller.params import FeederParams
from controller.signals import FeederCommand, FeederFault, FeederFeedback
from hardware.sim import kernels as K  # noqa: N812
from hardware.sim.params import FeederMotorParams


class FeederModel:
    def __init__(
        self,
        feeder: FeederParams,
        motor: FeederMotorParams,
        t1c_n: float,
        backdrive_coulomb_n: float = 0.0,
        backdrive_viscous_n_s_m: float = 0.0,
    ) -> None:
        for name, value in (
            ("backdrive_coulomb_n", backdrive_coulomb_n),
            ("backdrive_viscous_n_s_m", backdrive_viscous_n_s_m),
        ):
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name}: must be finite and >= 0, got {value!r}")
        self.params = feeder
        self.motor = motor
        self.state = np.zeros(K.N_FEEDER)
        v_max = feeder.max_line_speed_m_s
        self.state[K.F_MASS] = motor.time_constant_s * motor.stall_force_n / v_max
        self.state[K.F_STALL] = motor.stall_force_n
        self.state[K.F_VMAX] = v_max
        self.state[K.F_T1C] = t1c_n
        self.state[K.F_BD_COULOMB] = backdrive_coulomb_n
        self.state[K.F_BD_VISCOUS] = backdrive_viscous_n_s_m
        self.command = FeederCommand.hold()
        self.set_command(self.command)
        self.wheel_angle_rad = 0.0
        self._seq = 0
        self._next_sample_k = 0
        self._last: FeederFeedback | None = None
        self._prev_ticks = 0
        self._prev_t: float | None = None

    def set_command(self, cmd: FeederCommand) -> None:
        if not isinstance(cmd, FeederCommand):
            raise TypeError(f"set_command: expected FeederCommand, got {type(cmd).__name__}")
        if not math.isfinite(cmd.pwm) or not -1.0 <= cmd.pwm <= 1.0:
            raise ValueError(f"pwm: must be finite and in [-1, 1], got {cmd.pwm!r}")
        self.command = cmd
        self.state[K.F_PWM] = cmd.pwm
        self.state[K.F_ENABLED] = 1.0 if cmd.enable else 0.0
        self.state[K.F_BRAKED] = 1.0 if cmd.brake else 0.0

    # -- kinematics ------------------------------------------------------------------------
    def on_paid(self, paid_m: float) -> None:
        self.wheel_angle_rad += paid_m / self.params.wheel_radius_m

    @property
    def ticks(self) -> int:
        return math.floor(self.wheel_angle_rad * self.params.ticks_per_rev / (2.0 * math.pi) + 1e-9)

    @property
    def line_speed_m_s(self) -> float:
        return float(self.state[K.F_SPEED])

    @property
    def tension_n(self) -> float:
        return float(self.state[K.F_TENSION])

    @property
    def pwm_applied(self) -> float:
        c = self.command
        return c.pwm if (c.enable and not c.brake) else 0.0

    def motor_force_n(self) -> float:
        """Line force of the motor: F_stall (pwm - v / v_max), 0 when disabled or braked."""
        c = self.command
        if not c.enable or c.brake:
            return 0.0
        s = self.state
        return float(s[K.F_STALL] * (c.pwm - s[K.F_SPEED] / s[K.F_VMAX]))

    def motor_current_a(self) -> float:
        """i = torque / k_t + i_0 sign(v): the torque is the motor force at the wheel, which in
        steady state balances the tension (times R) and the friction T_1c."""
        c = self.command
        if not c.enable or c.brake:
            return 0.0
        m = self.motor
        v = self.line_speed_m_s
        i0 = m.no_load_current_a * (1.0 if v > 1e-6 else -1.0 if v < -1e-6 else 0.0)
        return self.motor_force_n() * self.params.wheel_radius_m / m.torque_constant_n_m_a + i0

    # -- feedback samples --------------------------------------------------------------------
    def maybe_sample(self, t_s: float) -> None:
        """Produce the samples due by ``t_s`` at the board's feedback rate (newest kept)."""
        rate = self.motor.feedback_rate_hz
        if self._next_sample_k / rate > t_s + 1e-9:
            return
        while (self._next_sample_k + 1) / rate <= t_s + 1e-9:
            self._next_sample_k += 1
        self._next_sample_k += 1
        ticks = self.ticks
        if self._prev_t is None or t_s <= self._prev_t:
            speed = self.line_speed_m_s / self.params.wheel_radius_m
        else:
            speed = (
                (ticks - self._prev_ticks)
                * 2.0
                * math.pi
                / self.params.ticks_per_rev
                / (t_s - self._prev_t)
            )
        self._prev_ticks, self._prev_t = ticks, t_s
        current = self.motor_current_a()
        m = self.motor
        self._last = FeederFeedback(
            t_s=t_s,
            seq=self._seq,
            encoder_ticks=ticks,
            wheel_speed_rad_s=speed,
            pwm_applied=self.pwm_applied,
            motor_current_a=current,
            supply_voltage_v=m.supply_voltage_v - m.supply_resistance_ohm * abs(current),
            faults=FeederFault.NONE,
            brake_engaged=self.command.brake,
        )
        self._seq += 1

    def feedback(self) -> FeederFeedback | None:
        return self._last
