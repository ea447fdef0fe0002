"""usv_follow (controller/usv.py; issue 14): the band's hysteresis against hand-computed
targets, the fail-safe hold on every stale or implausible input, and the tick's handling of
SetUsvFollow, STOP and the USV's feed-forward in gap mode."""

from __future__ import annotations

import math

import pytest

from controller.commands import AlarmCode, Mode, OperatorCommand, SetMode, SetUsvFollow, Stop
from controller.config import ControllerConfig, UsvFollowConfig
from controller.signals import (
    FeederFeedback,
    FlexSample,
    SpeedSource,
    UsvTarget,
    UsvTelemetry,
    VehicleTelemetry,
)
from controller.step import FeederController, TickInputs, TickOutput
from controller.usv import UsvFollower, UsvState, closing_speed_m_s
from tests.doubles import SettableGap
from tests.unit.test_step import ConstantModel

CFG = UsvFollowConfig()  # inner 3 m, outer 8 m, max step 50 m, 2 s


def usv_at(n: float, e: float, t: float = 0.0, **kw: object) -> UsvTelemetry:
    fields: dict = {"guided": True, "armed": True} | kw
    return UsvTelemetry(t, 0, n, e, fields.pop("vn", 0.0), fields.pop("ve", 0.0), 0.0, **fields)


def rov_at(n: float | None, e: float | None, t: float = 0.0, **kw: object) -> VehicleTelemetry:
    return VehicleTelemetry(t, 0, 0.3, SpeedSource.MEASURED, 2.0, 0.0, north_m=n, east_m=e, **kw)


def test_the_band_holds_then_closes_to_the_inner_offset() -> None:
    f = UsvFollower(CFG)
    f.set_enabled(True)
    d = f.update(0.0, usv_at(0.0, 0.0), rov_at(5.0, 0.0))  # 5 m: inside the band
    assert d.state is UsvState.HOLDING and d.target == UsvTarget(0.0, 0.0)
    assert d.offset_m == pytest.approx(5.0)
    d = f.update(0.1, usv_at(0.1, 0.0, 0.1), rov_at(8.0, 0.0, 0.1))  # drifted; 7.9 m: holds
    assert d.state is UsvState.HOLDING and d.target == UsvTarget(0.0, 0.0)  # where it began
    d = f.update(0.2, usv_at(0.0, 0.0, 0.2), rov_at(6.0, 8.0, 0.2))  # 10 m > 8 m: follows
    assert d.state is UsvState.FOLLOWING
    assert d.target is not None and not d.target.hold
    # 3 m short of the ROV on the line from the USV: (6, 8) * (10 - 3) / 10
    assert (d.target.north_m, d.target.east_m) == pytest.approx((4.2, 5.6))
    d = f.update(0.3, usv_at(3.0, 4.0, 0.3), rov_at(6.0, 8.0, 0.3))  # 5 m: still going
    assert d.state is UsvState.FOLLOWING
    assert (d.target.north_m, d.target.east_m) == pytest.approx((4.2, 5.6))
    d = f.update(0.4, usv_at(4.2, 5.6, 0.4), rov_at(6.0, 8.0, 0.4))  # 3 m: holds there
    assert d.state is UsvState.HOLDING and d.target == UsvTarget(4.2, 5.6)


def test_a_target_is_at_most_max_step_from_the_usv() -> None:
    f = UsvFollower(CFG)
    f.set_enabled(True)
    d = f.update(0.0, usv_at(0.0, 0.0), rov_at(0.0, 300.0))
    assert d.target is not None and d.target.east_m == pytest.approx(CFG.max_step_m)


@pytest.mark.parametrize(
    ("usv", "rov", "why"),
    [
        (None, rov_at(1.0, 1.0), "no USV telemetry"),
        (usv_at(0.0, 0.0, t=-2.5), rov_at(1.0, 1.0), "USV telemetry older than 2.0 s"),
        (usv_at(0.0, 0.0, link_ok=False), rov_at(1.0, 1.0), "USV telemetry older"),
        (usv_at(0.0, 0.0, guided=False), rov_at(1.0, 1.0), "not in GUIDED"),
        (usv_at(math.nan, 0.0), rov_at(1.0, 1.0), "not a finite number"),
        (usv_at(0.0, 0.0, vn=math.inf), rov_at(1.0, 1.0), "not a finite number"),
        (usv_at(0.0, 0.0), rov_at(None, None), "the ROV's position is unknown"),
        (usv_at(0.0, 0.0), rov_at(1.0, 1.0, t=-2.5), "ROV position older than 2.0 s"),
        (usv_at(0.0, 0.0), rov_at(1.0, math.nan), "not a finite number"),
    ],
)
def test_any_stale_input_holds_the_usv(
    usv: UsvTelemetry | None, rov: VehicleTelemetry, why: str
) -> None:
    f = UsvFollower(CFG)
    f.set_enabled(True)
    f.update(0.0, usv_at(0.0, 0.0), rov_at(20.0, 0.0))  # following
    d = f.update(0.0, usv, rov)
    assert d.state is UsvState.HELD and d.target == UsvTarget(0.0, 0.0, hold=True)
    assert why in d.reason


def test_off_sends_one_hold_then_nothing() -> None:
    f = UsvFollower(CFG)
    assert f.update(0.0, usv_at(0.0, 0.0), rov_at(20.0, 0.0)).target is None  # never on
    f.set_enabled(True)
    assert f.update(0.0, usv_at(0.0, 0.0), rov_at(20.0, 0.0)).state is UsvState.FOLLOWING
    f.set_enabled(False)
    d = f.update(0.1, usv_at(1.0, 0.0, 0.1), rov_at(20.0, 0.0, 0.1))
    assert d.state is UsvState.OFF and d.target is not None and d.target.hold
    assert f.update(0.2, usv_at(1.0, 0.0, 0.2), rov_at(20.0, 0.0, 0.2)).target is None


def test_a_straight_survey_leg_moves_the_usv_no_more_than_the_rov() -> None:
    """ROV at 0.5 m/s along east for 200 s (100 m); an ideal USV reaching each target at
    1.5 m/s. The offset never exceeds outer_m by more than one tick of relative motion, and
    the USV travels the ROV's path less the final offset (100 m - [3, 8] m)."""
    f = UsvFollower(CFG)
    f.set_enabled(True)
    dt, usv = 0.1, [0.0, 0.0]
    travel, worst = 0.0, 0.0
    for k in range(2000):
        t = k * dt
        rov = rov_at(0.0, 0.5 * t, t)
        d = f.update(t, usv_at(usv[0], usv[1], t), rov)
        assert d.offset_m is not None and d.target is not None
        worst = max(worst, d.offset_m)
        dn, de = d.target.north_m - usv[0], d.target.east_m - usv[1]
        r = math.hypot(dn, de)
        step = min(r, 1.5 * dt)
        if r > 0:
            usv = [usv[0] + dn * step / r, usv[1] + de * step / r]
            travel += step
    assert worst <= CFG.outer_m + 0.5 * dt + 1e-9
    final_offset = 0.5 * 1999 * dt - usv[1]
    assert CFG.inner_m - 1e-6 <= final_offset <= CFG.outer_m + 1e-6
    assert travel == pytest.approx(0.5 * 1999 * dt - final_offset, abs=1e-6)


def test_closing_speed() -> None:
    """USV at (0, 0) going (1, 1) m/s, ROV at (3, 4) going 0.3 m/s north: the USV closes at
    (3 + 4) / 5 = 1.4 m/s, the ROV opens at 0.3 * 3 / 5 = 0.18 m/s -> 1.22 m/s."""
    usv = usv_at(0.0, 0.0, vn=1.0, ve=1.0)
    assert closing_speed_m_s(usv, rov_at(3.0, 4.0)) == pytest.approx(1.22)
    # a USV keeping pace with the ROV: 0
    assert closing_speed_m_s(usv_at(0.0, 0.0, vn=0.3), rov_at(5.0, 0.0)) == pytest.approx(0.0)
    assert closing_speed_m_s(usv, rov_at(None, None)) is None


# ---------------------------------------------------------------------------- through the tick


def tick(
    c: FeederController, t: float, *cmds: OperatorCommand, usv: UsvTelemetry | None = None
) -> TickOutput:
    return c.tick(
        TickInputs(
            t,
            FeederFeedback(t, int(t * 25), 5000, 0.0, 0.0, 0.1, 12.0),
            FlexSample(t, int(t * 25), 2000),
            rov_at(20.0, 0.0, t),
            tuple(cmds),
            usv,
        )
    )


def controller() -> FeederController:
    return FeederController(ControllerConfig(), ConstantModel(0.7), SettableGap(0.9))


def test_set_usv_follow_needs_a_usv_that_can_follow() -> None:
    c = controller()
    o = tick(c, 0.0, SetUsvFollow(True))
    assert not o.results[0].accepted and "no USV" in o.results[0].reason
    o = tick(c, 0.04, SetUsvFollow(True), usv=usv_at(0.0, 0.0, t=0.04, guided=False))
    assert "not in GUIDED" in o.results[0].reason
    o = tick(c, 0.08, SetUsvFollow(True), usv=usv_at(0.0, 0.0, t=0.08))
    assert o.results[0].accepted and o.usv.state is UsvState.FOLLOWING
    assert o.status.usv_state == "following"
    # the USV falls silent: held, with a warning that says why
    o = tick(c, 3.0, usv=usv_at(0.0, 0.0, t=0.08))
    assert o.usv.state is UsvState.HELD and o.usv.target is not None and o.usv.target.hold
    alarms = {a.code: a for a in o.status.alarms}
    assert "USV holds position: USV telemetry older" in alarms[AlarmCode.USV_HELD].message
    # STOP holds everything: the feeder and the USV
    o = tick(c, 3.04, SetUsvFollow(True), usv=usv_at(0.0, 0.0, t=3.04))
    assert o.usv.state is UsvState.FOLLOWING
    o = tick(c, 3.08, Stop(), usv=usv_at(0.0, 0.0, t=3.08))
    assert o.usv.state is UsvState.OFF and o.usv.target is not None and o.usv.target.hold
    assert o.status.mode is Mode.HOLD


def test_gap_mode_hauls_in_the_slack_of_a_usv_closing_in() -> None:
    """Same gap error, the USV coming 0.4 m/s faster towards the ROV: the request is
    0.4 m/s lower (usv.feedforward = 1)."""
    speeds = []
    for vn in (0.0, 0.4):
        c = controller()
        t = 0.0
        tick(c, t, SetMode(Mode.GAP), usv=usv_at(0.0, 0.0, t=t, vn=vn))
        for k in range(1, 40):
            t = k * 0.04
            o = tick(c, t, usv=usv_at(0.0, 0.0, t=t, vn=vn))
        speeds.append(o.status.target_line_speed_m_s)
    assert speeds[0] - speeds[1] == pytest.approx(0.4, abs=0.02)
