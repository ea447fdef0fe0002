"""Inner loop of Figure 14 against hand computations: length from ticks, PI speed loop,
anti-windup, low-pass filter, PWM rate limit, approach caps at the length limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.feeder import (
    LengthCounter,
    SpeedGains,
    SpeedLoop,
    approach_speed_cap_m_s,
    clamp,
    length_limit_verdict,
    line_speed_m_s,
    rate_limit,
    tension_estimate_n,
)
from controller.params import FeederParams

FEEDER = FeederParams(wheel_radius_m=0.04, ticks_per_rev=2048)
MPT = 2.0 * math.pi * 0.04 / 2048  # 1.2271846e-4 m per tick


def test_metres_per_tick_is_2_pi_r_over_n() -> None:
    assert FEEDER.metres_per_tick == pytest.approx(1.2271846303085e-4, rel=1e-12)


def test_length_from_ticks_first_sample_is_the_initial_length() -> None:
    c = LengthCounter(10.0, FEEDER)
    assert c.length_m == 10.0 and c.ticks is None
    c.update(123_456, 0.0)  # the count since power-up is arbitrary: it defines ticks0
    assert c.length_m == 10.0
    c.update(123_456 + 1000, 0.5)  # 1000 ticks of payout = 0.12272 m
    assert c.length_m == pytest.approx(10.0 + 1000 * MPT, abs=1e-12)
    assert c.length_m == pytest.approx(10.122718463, abs=1e-9)
    c.update(123_456 - 2048, 5.0)  # one revolution of haul-in below the start: -0.2513 m
    assert c.length_m == pytest.approx(10.0 - 2.0 * math.pi * 0.04, abs=1e-12)


def test_same_sample_twice_does_not_count_twice() -> None:
    c = LengthCounter(5.0, FEEDER)
    c.update(0, 0.0)
    c.update(500, 0.1)
    c.update(500, 0.1)
    assert c.length_m == pytest.approx(5.0 + 500 * MPT)


def test_board_reset_rebases_without_changing_the_length() -> None:
    c = LengthCounter(5.0, FEEDER)
    c.update(0, 0.0)
    c.update(4000, 1.0)  # 0.49 m in 1 s: plausible
    before = c.length_m
    c.update(0, 1.04)  # the count restarted at 0: 4000 ticks in 40 ms is impossible
    assert c.length_m == pytest.approx(before)
    assert c.rebases == 1
    c.update(100, 1.08)
    assert c.length_m == pytest.approx(before + 100 * MPT)


def test_line_speed_is_omega_r() -> None:
    assert line_speed_m_s(10.0, 0.04) == pytest.approx(0.4)
    assert line_speed_m_s(-5.0, 0.04) == pytest.approx(-0.2)


def test_pi_steps_by_hand_without_filter() -> None:
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=0.5,
            ki_pwm_m=2.0,
            integral_bound_m=10.0,
            filter_tau_s=0.0,
            rate_limit_1_s=1000.0,
        )
    )
    # e = 1.0 - 0.2 = 0.8; I = 0.08; raw = 0.5*0.8 + 2*0.08 = 0.56
    assert loop.update(1.0, 0.2, 0.1) == pytest.approx(0.56)
    assert loop.integral_m == pytest.approx(0.08)
    # e = 0.5; I = 0.13; raw = 0.25 + 0.26 = 0.51
    assert loop.update(1.0, 0.5, 0.1) == pytest.approx(0.51)
    # negative error: e = -0.3 (target 0.2, measured 0.5); I = 0.13 - 0.012 = 0.118
    assert loop.update(0.2, 0.5, 0.04) == pytest.approx(0.5 * -0.3 + 2.0 * 0.118)


def test_low_pass_filter_by_hand() -> None:
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=0.5,
            ki_pwm_m=0.0,
            integral_bound_m=1.0,
            filter_tau_s=0.1,
            rate_limit_1_s=1000.0,
        )
    )
    # raw = 0.5 * 1.0 = 0.5 every step; alpha = 1 - exp(-0.04/0.1) = 0.329680
    alpha = 1.0 - math.exp(-0.4)
    assert loop.update(1.0, 0.0, 0.04) == pytest.approx(alpha * 0.5)
    assert loop.update(1.0, 0.0, 0.04) == pytest.approx(0.5 * (1.0 - (1.0 - alpha) ** 2))
    assert 0.329 < alpha < 0.330


def test_raw_pwm_is_bounded_before_the_filter() -> None:
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=10.0,
            ki_pwm_m=0.0,
            integral_bound_m=1.0,
            filter_tau_s=0.0,
            rate_limit_1_s=1000.0,
        )
    )
    assert loop.update(1.0, 0.0, 0.04) == 1.0
    assert loop.raw == 1.0
    assert loop.update(-1.0, 0.0, 0.04) == -1.0


def test_anti_windup_bounds_the_integral_under_saturation() -> None:
    bound = 0.3
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=0.6,
            ki_pwm_m=4.0,
            integral_bound_m=bound,
            filter_tau_s=0.0,
            rate_limit_1_s=1000.0,
        )
    )
    # wheel stalled at 0 with a 1 m/s target for 10 s: the unbounded sum would be 10 m
    for _ in range(250):
        loop.update(1.0, 0.0, 0.04)
    assert loop.integral_m == pytest.approx(bound)
    assert loop.raw == 1.0
    # target 0 with the wheel still running at 0.5 m/s: e = -0.5, so I falls by 0.02 per step
    # from the bound and raw = 0.6 * -0.5 + 4 (0.3 - 0.02 k): it leaves saturation at once.
    outs = [loop.update(0.0, 0.5, 0.04) for _ in range(10)]
    expected = [clamp(-0.3 + 4.0 * (0.3 - 0.02 * k), -1.0, 1.0) for k in range(1, 11)]
    assert outs == pytest.approx(expected)
    # without a bound the integral would be 10 m and the output would stay saturated
    assert outs[-1] == pytest.approx(-0.3 + 4.0 * 0.1)


def test_rate_limit_bounds_each_step() -> None:
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=10.0,
            ki_pwm_m=0.0,
            integral_bound_m=1.0,
            filter_tau_s=0.0,
            rate_limit_1_s=5.0,
        )
    )
    assert loop.update(1.0, 0.0, 0.04) == pytest.approx(0.2)  # 5 /s * 0.04 s
    assert loop.update(1.0, 0.0, 0.04) == pytest.approx(0.4)
    assert loop.update(-1.0, 0.0, 0.04) == pytest.approx(0.2)


def test_reset_seeds_the_integral_for_a_bumpless_start() -> None:
    loop = SpeedLoop(
        SpeedGains(
            kp_pwm_s_m=0.6,
            ki_pwm_m=4.0,
            integral_bound_m=0.3,
            filter_tau_s=0.05,
            rate_limit_1_s=5.0,
        )
    )
    loop.reset(pwm=0.25, target_m_s=0.3, measured_m_s=0.3)
    assert loop.integral_m == pytest.approx(0.25 / 4.0)
    # same target and measurement: the output stays exactly where it was
    assert loop.update(0.3, 0.3, 0.04) == pytest.approx(0.25)


def test_set_gains_keeps_the_integral_term() -> None:
    loop = SpeedLoop(SpeedGains(0.6, 4.0, 0.3, 0.0, 1000.0))
    loop.reset(pwm=0.4, target_m_s=0.0, measured_m_s=0.0)  # ki I = 0.4
    loop.set_gains(SpeedGains(0.6, 2.0, 0.3, 0.0, 1000.0))
    assert 2.0 * loop.integral_m == pytest.approx(0.4)
    assert loop.update(0.0, 0.0, 0.04) == pytest.approx(0.4)


def test_slew_to_zero() -> None:
    loop = SpeedLoop(SpeedGains(0.6, 4.0, 0.3, 0.0, 5.0))
    loop.reset(pwm=0.5)
    assert loop.slew_to_zero(0.04) == pytest.approx(0.3)
    assert loop.slew_to_zero(0.04) == pytest.approx(0.1)
    assert loop.slew_to_zero(0.04) == 0.0


def test_approach_cap_by_hand() -> None:
    # d = 0.5 m, a = 1.5: sqrt(0.5*1.5*0.5) = 0.6124; k d = 1.5*0.5 = 0.75 -> 0.6124
    assert approach_speed_cap_m_s(0.5, 1.5, 1.5) == pytest.approx(math.sqrt(0.375))
    # d = 0.01: sqrt(0.0075) = 0.0866; k d = 0.015 -> 0.015
    assert approach_speed_cap_m_s(0.01, 1.5, 1.5) == pytest.approx(0.015)
    assert approach_speed_cap_m_s(0.0, 1.5, 1.5) == 0.0
    assert approach_speed_cap_m_s(-1.0, 1.5, 1.5) == 0.0


def test_length_limit_verdict() -> None:
    v = length_limit_verdict(24.99995, 1.0, 25.0, 1.5, 1.5, MPT)  # within one tick of max
    assert v.at_max and not v.at_min and v.payout_cap_m_s == 0.0
    assert v.haulin_cap_m_s > 1.0
    v = length_limit_verdict(1.0, 1.0, 25.0, 1.5, 1.5, MPT)
    assert v.at_min and v.haulin_cap_m_s == 0.0
    v = length_limit_verdict(24.0, 1.0, 25.0, 1.5, 1.5, MPT)
    assert not v.at_max and v.payout_cap_m_s == pytest.approx(math.sqrt(0.75))


def test_rate_limit_function() -> None:
    assert rate_limit(1.0, 0.0, 0.06) == pytest.approx(0.06)
    assert rate_limit(-1.0, 0.5, 0.06) == pytest.approx(0.44)
    assert rate_limit(0.51, 0.5, 0.06) == pytest.approx(0.51)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.0, 0.2)), min_size=1, max_size=60
    ),
    st.floats(0.0, 5.0),
    st.floats(0.0, 20.0),
    st.floats(0.01, 1.0),
    st.floats(0.0, 0.3),
    st.floats(0.5, 20.0),
)
def test_speed_loop_invariants(
    steps: list[tuple[float, float, float]],
    kp: float,
    ki: float,
    bound: float,
    tau: float,
    rate: float,
) -> None:
    loop = SpeedLoop(SpeedGains(kp, ki, bound, tau, rate))
    prev = 0.0
    for target, measured, dt in steps:
        pwm = loop.update(target, measured, dt)
        assert -1.0 <= pwm <= 1.0
        assert abs(loop.integral_m) <= bound + 1e-12
        assert abs(pwm - prev) <= rate * dt + 1e-12
        prev = pwm


def test_tension_estimate_by_hand() -> None:
    # hauling in (v < 0) against the cable: i = -2.0 A, k_t 0.12, i_0 0.15, R 0.04, T_1c 0.03
    # F = 0.12 (-2.0 + 0.15) / 0.04 = -5.55 N; T = -0.03 + 5.55 = 5.52 N
    assert tension_estimate_n(-2.0, -0.3, 0.04, 0.12, 0.15, 0.03) == pytest.approx(5.52)
    # holding still at 1 A of haul-in current: F = -3.0 N -> T = 3.0 N
    assert tension_estimate_n(-1.0, 0.0, 0.04, 0.12, 0.15, 0.03) == pytest.approx(3.0)
    # driving payout (motor pushes): no tension, never negative
    assert tension_estimate_n(1.0, 0.3, 0.04, 0.12, 0.15, 0.03) == 0.0
