"""The 3D view's default camera (app.scene3d.frame_scene), checked analytically with a pinhole
projection: every buoy, the ballast and the ROV project inside the view, at the dashboard's
aspect and at wider ones; the gap label's anchor is above the buoys by at least its height,
and the label is in view too."""

from __future__ import annotations

import asyncio
import dataclasses
import math

import numpy as np
import pytest

from app.runtime.factory import build_sim_runtime
from app.scene3d import (
    BUOY_HALF_HEIGHT_M,
    CAMERA_FOV_RAD,
    CAMERA_MIN_ASPECT,
    SceneGeometry,
    fit_camera,
    frame_scene,
    gap_label_anchor,
    points_of_interest,
    project,
    scene_geometry,
)


def sim_geometry(ticks: int = 40) -> SceneGeometry:
    async def run() -> object:
        runtime = build_sim_runtime(lockstep=True)
        try:
            return await runtime.run_ticks(ticks)
        finally:
            await runtime.stop()

    return scene_geometry(asyncio.run(run()))  # type: ignore[arg-type]


def inside(ndc: np.ndarray, bound: float = 1.0) -> bool:
    return bool(
        np.all(ndc[:, 2] > 0) and np.all(np.abs(ndc[:, 0]) <= bound)
        and np.all(np.abs(ndc[:, 1]) <= bound)
    )  # fmt: skip


def test_projection_is_a_pinhole() -> None:
    """The check's own ruler: a point on the axis projects to the centre, a point at the top
    edge of the vertical field of view to y = 1, at the side edge to x = 1."""
    pos, at = np.array([0.0, -5.0, 0.0]), np.zeros(3)
    fov, aspect = math.radians(60.0), 2.0
    t = math.tan(fov / 2.0)
    pts = [[0, 0, 0], [0, 0, 5 * t], [5 * t * aspect, 0, 0], [0, 5.0, 0]]
    ndc = project(pts, pos, at, fov, aspect)
    assert np.allclose(ndc[0, :2], 0) and math.isclose(ndc[0, 2], 5.0)
    assert math.isclose(ndc[1, 1], 1.0) and math.isclose(ndc[2, 0], 1.0)
    assert ndc[3, 2] == pytest.approx(10.0)


def test_fit_camera_is_tight_on_a_box() -> None:
    """The least distance: some point touches the margin, none is beyond it."""
    pts = np.array([[x, y, z] for x in (0, 4) for y in (-1, 1) for z in (-2, 0)], dtype=float)
    for aspect in (1.0, 2.0, 3.0):
        pos, at = fit_camera(pts, CAMERA_FOV_RAD, aspect, margin=0.8)
        ndc = project(pts, pos, at, CAMERA_FOV_RAD, aspect)
        assert inside(ndc, 0.8 + 1e-9)
        assert max(np.abs(ndc[:, 0]).max(), np.abs(ndc[:, 1]).max()) == pytest.approx(0.8)


@pytest.mark.parametrize("ticks", [1, 40, 250])
def test_default_camera_sees_the_v_and_the_rov(ticks: int) -> None:
    g = sim_geometry(ticks)
    cam = frame_scene(g)
    assert cam.fov_rad == CAMERA_FOV_RAD
    poi = points_of_interest(g)
    for aspect in (CAMERA_MIN_ASPECT, 2.5, 4.0):  # the dashboard's box and wider
        ndc = project(poi, cam.position, cam.look_at, cam.fov_rad, aspect)
        assert inside(ndc), (aspect, ndc)
    # each part's centre, named: every buoy, the ballast, the ROV
    named = np.vstack([g.buoys, g.ballast, g.rov])
    assert inside(project(named, cam.position, cam.look_at, cam.fov_rad, CAMERA_MIN_ASPECT))
    # the label: one label height above the buoys' tops, and in view
    anchor = gap_label_anchor(g.buoys, cam.label_height_m)
    top = float(g.buoys[:, 2].max()) + BUOY_HALF_HEIGHT_M
    assert anchor[2] - top >= cam.label_height_m - 1e-12
    assert cam.label_height_m > 0.0
    label_top = anchor + np.array([0.0, 0.0, cam.label_height_m])
    assert inside(project([anchor, label_top], cam.position, cam.look_at, cam.fov_rad, 2.0))
    # the label is readable: at least 4 % of the view's height
    px = project([anchor, label_top], cam.position, cam.look_at, cam.fov_rad, 2.0)
    assert (px[1, 1] - px[0, 1]) / 2.0 >= 0.04


def test_the_first_frame_framing_holds_as_the_scene_settles() -> None:
    """The camera is set from the first frame; the ROV floats up and the V sinks over the
    next seconds: 10 s later every part is still in view."""
    cam = frame_scene(sim_geometry(1))
    later = sim_geometry(250)
    ndc = project(points_of_interest(later), cam.position, cam.look_at, cam.fov_rad, 2.0)
    assert inside(ndc), ndc


def test_label_anchor_rule() -> None:
    buoys = np.array([[1.0, 0.0, -1.0], [1.5, 0.0, -0.8]])
    a = gap_label_anchor(buoys, 0.2)
    assert a[0] == pytest.approx(1.25) and a[2] == pytest.approx(-0.8 + BUOY_HALF_HEIGHT_M + 0.2)


def test_without_a_v_the_camera_frames_the_rov() -> None:
    g = dataclasses.replace(sim_geometry(1), has_vsystem=False)
    cam = frame_scene(g)
    assert cam.label_height_m == 0.0
    ndc = project(points_of_interest(g), cam.position, cam.look_at, cam.fov_rad, 2.0)
    assert inside(ndc) and len(ndc) == 8
