"""The 3D view over the real simulated plant: geometry matches the plant's truth in the view
frame, frames are drawn by the viser thread on a loopback port, and its panel is read-only."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

import numpy as np
import viser
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from app.runtime.factory import build_sim_runtime
from app.scene3d import ARM_LENGTH_M, scene_geometry
from tests.api.helpers import VW, state, wait_for
from tests.api.test_viewer_door import decode_batch


def test_geometry_is_the_plant_truth_in_the_view_frame() -> None:
    async def run() -> object:
        runtime = build_sim_runtime(lockstep=True)
        try:
            return await runtime.run_ticks(40)
        finally:
            await runtime.stop()

    snap = asyncio.run(run())
    plant = snap.plant  # type: ignore[attr-defined]
    g = scene_geometry(snap)
    assert g.estimated is False and g.has_vsystem
    assert g.tether_points.shape == plant.nodes_m.shape
    # z down (plant) -> z up (view), y flipped; x kept
    assert np.allclose(
        g.rov, [plant.rov_position_m[0], -plant.rov_position_m[1], -plant.rov_position_m[2]]
    )
    assert np.allclose(g.tether_points[:, 2], -plant.nodes_m[:, 2])
    gap = float(np.linalg.norm(g.buoys[1] - g.buoys[0]))
    assert math.isclose(gap, plant.true_gap_m, rel_tol=1e-9)
    assert g.gap_m == plant.true_gap_m and f"{plant.true_gap_m:.3f}" in g.label
    # each V arm is at most ell long (the cable between a buoy and the ballast)
    for b in g.buoys:
        assert float(np.linalg.norm(b - g.ballast)) <= ARM_LENGTH_M + 1e-6


def test_hardware_snapshot_draws_the_estimated_v() -> None:
    async def run() -> object:
        runtime = build_sim_runtime(lockstep=True)
        try:
            return await runtime.run_ticks(5)
        finally:
            await runtime.stop()

    import dataclasses

    snap = asyncio.run(run())
    hw = dataclasses.replace(snap, plant=None, plant_kind="hardware", sim=None)  # type: ignore[type-var]
    g = scene_geometry(hw)
    assert g.estimated and "ESTIMATED" in g.label
    gap = snap.status.gap_m  # type: ignore[attr-defined]
    if gap is not None:
        assert math.isclose(float(np.linalg.norm(g.buoys[1] - g.buoys[0])), gap, rel_tol=1e-9)
    for b in g.buoys:
        assert math.isclose(float(np.linalg.norm(b - g.ballast)), ARM_LENGTH_M, rel_tol=1e-9)


def test_viser_view_is_read_only_on_a_loopback_port(
    settings_factory: Callable[..., Settings],
) -> None:
    """viser binds 127.0.0.1 on a free internal port (whatever `host` says), draws, and its
    panel announces text only: no button, dropdown or other input a client could drive."""
    settings = settings_factory(viewer_enabled=True, host="0.0.0.0")
    assert settings.viewer_port == 0
    with TestClient(create_app(settings)) as client:
        scene = client.app.state.scene  # type: ignore[attr-defined]
        assert scene is not None
        wait_for(lambda: scene.frames >= 10)
        assert scene.server.get_host() == "127.0.0.1" and scene.port not in (0, settings.port)
        assert wait_for(lambda: scene._status_md.content.startswith("**hold**"))
        assert client.get("/api/v1/info", headers=VW).json()["viewer_url"] == "viewer/"
        # through the console's proxy (a viewer token): the scene and the text, nothing else
        with client.websocket_connect(
            "/viewer", subprotocols=[f"viser-v{viser.__version__}"], headers=VW
        ) as ws:
            messages: list[dict[str, object]] = []
            while not any(m["type"] == "ReplayDoneMessage" for m in messages):
                messages.extend(decode_batch(ws.receive_bytes()))
        kinds = {str(m["type"]) for m in messages if "props" in m}
        gui = {k for k in kinds if k.startswith("Gui")}
        assert gui == {"GuiMarkdownMessage"}, gui
        assert {"/tether", "/rov", "/feeder"} <= {str(m.get("name")) for m in messages}
        assert state(client, VW)["mode"] == "hold"
