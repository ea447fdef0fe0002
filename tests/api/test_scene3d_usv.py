"""The 3D view with the feeder on the USV (issue 14): the hull under the feeder, the USV's
wake and the ROV's track (app/scene3d.py Wake, SceneView.draw)."""

from __future__ import annotations

import asyncio
import math

import numpy as np

from app.runtime.clock import LockstepClock
from app.runtime.factory import build_sim_runtime, demo_scenario
from app.scene3d import SceneView, Wake, scene_geometry
from controller.commands import Mode, SetMode, SetUsvFollow
from controller.signals import RovSetpoint


def test_a_wake_keeps_points_a_step_apart_and_is_bounded() -> None:
    w = Wake(min_step_m=0.5, max_points=4)
    assert w.segments().shape == (0, 2, 3)
    kept = [w.add(np.array([x, 0.0, 0.0])) for x in (0.0, 0.2, 0.6, 1.2, 1.3, 2.0, 3.0)]
    assert kept == [True, False, True, True, False, True, True]
    segs = w.segments()
    assert segs.shape == (3, 2, 3)  # 4 points kept at most: 0.6, 1.2, 2.0, 3.0
    assert np.allclose(segs[:, 0, 0], [0.6, 1.2, 2.0]) and np.allclose(
        segs[:, 1, 0], [1.2, 2.0, 3.0]
    )
    assert not w.add(np.array([math.nan, 0.0, 0.0]))


def test_the_view_draws_the_usv_and_both_tracks() -> None:
    async def run() -> tuple[object, object]:
        rt = build_sim_runtime(
            scenario=demo_scenario(with_usv=True), clock=LockstepClock(), loop_hz=25.0
        )
        await rt.run_ticks(2)
        rt.post(SetMode(Mode.GAP, source="t"))
        rt.post(SetUsvFollow(True, source="t"))
        await rt.sim.drive_rov(RovSetpoint(0.4, 2.0, 0.0))
        first = await rt.run_ticks(1)
        last = await rt.run_ticks(40 * 25)
        await rt.stop()
        return first, last

    first, last = asyncio.run(run())
    view = SceneView(build_sim_runtime(lockstep=True))  # its server draws what it is given
    try:
        for snap in (first, last):
            view.draw(scene_geometry(snap), snap)  # type: ignore[arg-type]
        g = scene_geometry(last)  # type: ignore[arg-type]
        assert g.usv is not None and g.usv[0] > 10.0  # the hull went with the ROV
        assert (
            "usv" in view._handles and "usv_wake" in view._handles and "rov_wake" in view._handles
        )
        segs = view.wakes["usv"].segments()
        assert len(segs) >= 1 and float(segs[-1, 1, 0]) > float(segs[0, 0, 0]) + 8.0
        assert abs(float(segs[-1, 1, 2])) < 0.5  # the USV's wake is on the surface
        assert float(view.wakes["rov"].segments()[-1, 1, 2]) < -1.0  # the ROV's at its depth
    finally:
        view.server.stop()
