"""The viser 3D view of the V-system: tether, buoys, ballast, ROV, feeder, water, current, gap.

`scene_geometry(snapshot)` is pure (plant frame -> view frame, the estimated V in hardware mode)
and tested on its own; `SceneView` draws it at up to 30 Hz from its own thread, every frame
inside one `server.atomic()` block.

The view is read-only: viser listens on 127.0.0.1 only, on an internal port, and its GUI panel
holds status text and no input at all (no button, dropdown, slider), so nothing a client of
that port sends can reach the feeder. Browsers reach the view through the console's own port
(``app.api.viewer``: the same tokens, a proxy under /viewer); the commands are on the console
page around it, through REST.

Frames: the plant's world frame is x forward (away from the feeder), y right, z DOWN; the
view is z UP, so a plant point (x, y, z) is drawn at (x, -y, -z) (two flips: still
right-handed). In hardware mode the shape is unknown: the view draws the V reconstructed
from the measured gap (the two arms of length ell, eqs. 1-2 of the paper: ballast depth
h = sqrt(ell^2 - (gap/2)^2) below the buoys) and labels it "estimated".
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from app.runtime.api import PlantView, RuntimeAPI, RuntimeSnapshot
from controller.params import VSystemParams

log = logging.getLogger(__name__)

ARM_LENGTH_M = VSystemParams().arm_length_m
Vec3 = tuple[float, float, float]
FloatArray = npt.NDArray[np.float64]


def to_view(p: Any) -> FloatArray:
    """Plant frame (z down) -> view frame (z up)."""
    a = np.asarray(p, dtype=float).reshape(-1, 3)
    return np.stack([a[:, 0], -a[:, 1], -a[:, 2]], axis=1)


def yaw_to_wxyz(yaw_rad: float) -> tuple[float, float, float, float]:
    """Heading about the plant's z (down) axis -> quaternion about the view's z (up) axis."""
    half = -0.5 * yaw_rad  # a right turn (positive yaw, z down) is negative about z up
    return (math.cos(half), 0.0, 0.0, math.sin(half))


@dataclass(frozen=True, slots=True)
class SceneGeometry:
    """Everything the view draws, in the view frame (metres, z up)."""

    estimated: bool
    tether_points: FloatArray  # (N, 3)
    buoys: FloatArray  # (2, 3)
    ballast: FloatArray  # (3,)
    rov: FloatArray  # (3,)
    rov_yaw_rad: float
    feeder: FloatArray  # (3,)
    gap_m: float | None
    current_m_s: FloatArray  # (3,) in the view frame
    has_vsystem: bool
    seabed_z_m: float
    label: str
    usv: FloatArray | None = None  # (3,) the USV carrying the feeder (issue 14)
    usv_yaw_rad: float = 0.0


def estimated_v(gap_m: float, centre: FloatArray, arm_length_m: float = ARM_LENGTH_M) -> FloatArray:
    """Buoy 1, ballast, buoy 2 of a symmetric V with the measured gap (view frame)."""
    half = min(max(gap_m, 0.0), 2.0 * arm_length_m) / 2.0
    drop = math.sqrt(max(arm_length_m**2 - half**2, 0.0))
    c = np.asarray(centre, dtype=float)
    offsets = np.array([[-half, 0.0, 0.0], [0.0, 0.0, -drop], [half, 0.0, 0.0]])
    out: FloatArray = c + offsets
    return out


def _plant_geometry(plant: PlantView, gap_m: float | None, seabed_depth_m: float) -> SceneGeometry:
    """The simulated plant's truth in the view frame."""
    pts = to_view(plant.nodes_m)
    buoys, ballast = plant.buoys_m, plant.ballast_m
    has_v = buoys is not None and ballast is not None
    g = plant.true_gap_m if plant.true_gap_m is not None else gap_m
    label = "SIMULATION" + ("" if g is None else f"  gap {g:.3f} m")
    label += f"  pull {float(plant.pull_n):.2f} N"
    return SceneGeometry(
        estimated=False,
        tether_points=pts,
        buoys=to_view(buoys) if buoys is not None else np.zeros((2, 3)),
        ballast=to_view(ballast)[0] if ballast is not None else np.zeros(3),
        rov=to_view(plant.rov_position_m)[0],
        rov_yaw_rad=float(plant.rov_yaw_rad),
        feeder=to_view(plant.feeder_position_m)[0],
        usv=to_view(plant.usv_position_m)[0] if plant.usv_position_m is not None else None,
        usv_yaw_rad=float(plant.usv_yaw_rad) if plant.usv_yaw_rad is not None else 0.0,
        gap_m=None if g is None else float(g),
        current_m_s=to_view(plant.current_m_s)[0],
        seabed_z_m=-seabed_depth_m,
        label=label,
        has_vsystem=has_v,
    )


def scene_geometry(snap: RuntimeSnapshot, seabed_depth_m: float = 5.0) -> SceneGeometry:
    """The drawable scene of one runtime snapshot (sim: the plant's truth; hardware: the V
    estimated from the measured gap)."""
    status = snap.status
    gap = status.gap_m
    current = np.zeros(3)
    if snap.sim is not None:
        current = to_view(snap.sim.current_m_s)[0]
    if snap.plant is not None:
        return _plant_geometry(snap.plant, gap, seabed_depth_m)
    # hardware (or a plant without shape): the V reconstructed from the measured gap
    depth = status.depth_m if status.depth_m is not None else 1.5
    g = 2.0 * ARM_LENGTH_M * 0.6 if gap is None else float(gap)
    length = status.length_m if status.length_m is not None else 10.0
    reach = max(math.sqrt(max(length**2 - depth**2, 0.0)), 2.0)
    buoy_depth = max(depth - 0.5, 0.1)
    centre = np.array([reach - 1.0, 0.0, -buoy_depth])
    v = estimated_v(g, centre)
    rov = np.array([reach, 0.0, -depth])
    feeder = np.array([0.0, 0.0, 0.3])
    pts = np.vstack([feeder, v[0], v[1], v[2], rov])
    label = "ESTIMATED V (hardware)  gap " + ("unknown" if gap is None else f"{g:.3f} m")
    vyaw = snap.vehicle.yaw_rad if snap.vehicle is not None and snap.vehicle.yaw_rad else 0.0
    return SceneGeometry(
        estimated=True,
        tether_points=pts,
        buoys=np.array([v[0], v[2]]),
        ballast=v[1],
        rov=rov,
        rov_yaw_rad=float(vyaw),
        feeder=feeder,
        gap_m=None if gap is None else g,
        current_m_s=current,
        seabed_z_m=-seabed_depth_m,
        label=label,
        has_vsystem=True,
    )


BODY_SCALE = 3.0  # buoys (4.7 x 2.9 x 2.9 cm) and ballast (2.5 cm) drawn 3x: visible at 5 m
BUOY_HALF_HEIGHT_M = 0.029 * BODY_SCALE / 2.0
BALLAST_RADIUS_M = 0.0125 * BODY_SCALE
ROV_HALF_DIMENSIONS_M = (0.23, 0.17, 0.125)  # the drawn box (0.46 x 0.34 x 0.25 m)


# -- default camera: the V-system and the ROV in view, the gap label above the buoys ------

CAMERA_FOV_RAD = math.radians(55.0)  # vertical field of view of the default camera
# the narrowest box the dashboard gives the view (width / height: 1100 x 440 px at 1920 x 1080,
# 2:1 on a phone); wider boxes only show more to the sides (the vertical fit does not depend on
# the aspect). One camera for every browser: the console's proxy forwards nothing a browser
# sends to viser, its camera reports included, so the view cannot frame per client.
CAMERA_MIN_ASPECT = 2.0
# seen from the side (the ROV's port side, -y in the view frame), a little behind and above
CAMERA_DIRECTION = (-0.35, -1.0, 0.45)
FRAME_MARGIN = 0.8  # the points of interest stay within 80 % of the half-widths of the view
LABEL_VIEW_FRACTION = 0.07  # the gap label's height: 7 % of the view's height at its centre
SINK_ROOM_M = 0.5  # framed below the ballast: the V settles deeper in the first seconds
LABEL_BOX_FACTOR = 1.5  # a label's drawn box (line height, background padding) / font height


@dataclass(frozen=True, slots=True)
class CameraFrame:
    """A default camera (view frame, z up) and where the gap label goes under it."""

    position: FloatArray  # (3,)
    look_at: FloatArray  # (3,)
    fov_rad: float
    label_font_height_m: float  # the label's font height in scene units ("scene" sizing)
    label_height_m: float  # the label's drawn box height (font height x LABEL_BOX_FACTOR)


def camera_basis(position: Any, look_at: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(forward, right, up) unit vectors of a camera at ``position`` looking at ``look_at``,
    z up (no roll)."""
    f = np.asarray(look_at, dtype=float) - np.asarray(position, dtype=float)
    f = f / np.linalg.norm(f)
    r = np.cross(f, np.array([0.0, 0.0, 1.0]))
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    return f, r, u


def project(points: Any, position: Any, look_at: Any, fov_rad: float, aspect: float) -> FloatArray:
    """Pinhole projection of (N, 3) points to normalised device coordinates (N, 3): x, y in
    [-1, 1] inside the view, and the depth along the camera's axis (> 0: in front of it)."""
    f, r, u = camera_basis(position, look_at)
    q = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(position, dtype=float)
    depth = q @ f
    tan_v = math.tan(fov_rad / 2.0)
    out: FloatArray = np.stack(
        [(q @ r) / (depth * tan_v * aspect), (q @ u) / (depth * tan_v), depth], axis=1
    )
    return out


def fit_camera(
    points: Any,
    fov_rad: float = CAMERA_FOV_RAD,
    aspect: float = CAMERA_MIN_ASPECT,
    direction: Any = CAMERA_DIRECTION,
    margin: float = FRAME_MARGIN,
) -> tuple[FloatArray, FloatArray]:
    """Camera (position, look_at) seeing every point within ``margin`` of the view's half-width
    and half-height, from ``direction`` (look-at -> camera), at the least distance that does.

    For a point at q from the look-at point (camera axis f, right r, up u, distance D): its
    depth is D + q.f, and it is inside when |q.r| <= (D + q.f) tan(fov/2) aspect margin and
    |q.u| <= (D + q.f) tan(fov/2) margin; D is the largest of these bounds over the points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    look_at = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    f, r, u = camera_basis(look_at + d, look_at)
    q = pts - look_at
    tan_v = math.tan(fov_rad / 2.0) * margin
    tan_h = tan_v * aspect
    need = np.maximum(np.abs(q @ r) / tan_h, np.abs(q @ u) / tan_v) - q @ f
    distance = max(float(need.max()), 1.0)
    return look_at + distance * d, look_at


def gap_label_anchor(buoys: Any, label_height_m: float) -> FloatArray:
    """Where the gap label's bottom-centre anchor goes: midway between the buoys, one label
    height above the higher buoy's top (the label never covers a buoy)."""
    b = np.asarray(buoys, dtype=float).reshape(2, 3)
    mid = b.mean(axis=0)
    top = float(b[:, 2].max()) + BUOY_HALF_HEIGHT_M
    out: FloatArray = np.array([mid[0], mid[1], top + label_height_m])
    return out


def points_of_interest(g: SceneGeometry) -> FloatArray:
    """The parts the default camera must show: each buoy, the ballast and the ROV (with the
    extent they are drawn at)."""
    pts = [g.rov + np.array([sx, sy, sz]) * ROV_HALF_DIMENSIONS_M
           for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]  # fmt: skip
    if g.has_vsystem:
        for b in g.buoys:
            pts += [
                b + np.array([0.0, 0.0, BUOY_HALF_HEIGHT_M]),
                b - np.array([0.0, 0.0, BUOY_HALF_HEIGHT_M]),
            ]
        pts.append(g.ballast - np.array([0.0, 0.0, BALLAST_RADIUS_M]))
    return np.asarray(pts, dtype=float)


def frame_scene(
    g: SceneGeometry, fov_rad: float = CAMERA_FOV_RAD, aspect: float = CAMERA_MIN_ASPECT
) -> CameraFrame:
    """The default camera for a scene: buoys, ballast, ROV and the gap label (one label
    height above the buoys, LABEL_VIEW_FRACTION of the view's height tall) all in view."""
    pts = points_of_interest(g)
    # room for how the scene moves after this frame: the ROV floats up to the surface at rest
    # (the sim's ROV is buoyant), the V sinks a few decimetres as the tether settles
    room = [np.array([g.rov[0], g.rov[1], 0.0])]
    if g.has_vsystem:
        room.append(g.ballast - np.array([0.0, 0.0, SINK_ROOM_M]))
    pts = np.vstack([pts, room])
    position, look_at = fit_camera(pts, fov_rad, aspect)
    label_h = 0.0
    if g.has_vsystem:
        distance = float(np.linalg.norm(position - look_at))
        label_h = LABEL_VIEW_FRACTION * 2.0 * distance * math.tan(fov_rad / 2.0)
        anchor = gap_label_anchor(g.buoys, label_h)
        # the label's whole box (it is wider than tall: a few characters each side)
        half_w = 4.0 * label_h
        extra = [
            anchor + np.array([dx, 0.0, dz]) for dx in (-half_w, half_w) for dz in (0.0, label_h)
        ]
        position, look_at = fit_camera(np.vstack([pts, extra]), fov_rad, aspect)
    return CameraFrame(
        position=position,
        look_at=look_at,
        fov_rad=fov_rad,
        label_font_height_m=label_h / LABEL_BOX_FACTOR,
        label_height_m=label_h,
    )


VIEW_HOST = "127.0.0.1"  # never settings.host: the browser comes through the console's proxy


class LoopbackViser(viser.ViserServer):
    """viser on the loopback interface only, without its share-URL tunnel: any client of
    viser's port may send ``ShareUrlRequest``, which would open a tunnel to a public relay."""

    def __init__(self, port: int) -> None:
        # viser prints its own address at start: not where anyone should go (the console's
        # /viewer/ is), so that panel is dropped (once, at start-up) and logged instead
        with contextlib.redirect_stdout(io.StringIO()):
            super().__init__(host=VIEW_HOST, port=port, label="tetherctl", verbose=False)
        log.info("3D view: viser on %s:%d, proxied under /viewer/", VIEW_HOST, self.get_port())

    def request_share_url(self, verbose: bool = True) -> str | None:
        del verbose
        log.warning("3D view: share url refused (the view is served through the console only)")
        return None


class Wake:
    """A vehicle's recent track for the 3D view (issue 14: the USV's wake and the ROV's): a
    point kept each time the vehicle has moved ``min_step_m`` from the last one, at most
    ``max_points``, oldest dropped. ``segments()`` is what viser's line segments take."""

    def __init__(self, min_step_m: float = 0.5, max_points: int = 400) -> None:
        self.min_step_m = min_step_m
        self.max_points = max_points
        self._points: list[FloatArray] = []

    def add(self, position: FloatArray) -> bool:
        """Keep ``position`` if it is far enough from the last one; True when kept."""
        p = np.asarray(position, dtype=float)
        if not np.all(np.isfinite(p)):
            return False
        if self._points and float(np.linalg.norm(p - self._points[-1])) < self.min_step_m:
            return False
        self._points.append(p.copy())
        del self._points[: max(len(self._points) - self.max_points, 0)]
        return True

    def segments(self) -> FloatArray:
        """(N - 1, 2, 3) consecutive pairs (empty with fewer than two points)."""
        if len(self._points) < 2:
            return np.zeros((0, 2, 3))
        a = np.asarray(self._points)
        out: FloatArray = np.stack([a[:-1], a[1:]], axis=1)
        return out


class SceneView:
    """The viser server and its drawing thread (started and stopped by the app's lifespan).

    ``port`` 0 picks a free loopback port; `self.port` is the one bound."""

    def __init__(self, runtime: RuntimeAPI, port: int = 0, rate_hz: float = 30.0) -> None:
        self.runtime = runtime
        self.period_s = 1.0 / rate_hz
        self.server = LoopbackViser(port)
        self.frames = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scene3d", daemon=True)
        self._last_seq = -1
        self._handles: dict[str, Any] = {}
        self.camera: CameraFrame | None = None  # set from the first frame (frame_scene)
        self.wakes = {"usv": Wake(), "rov": Wake()}  # drawn when the feeder rides a USV
        self._build_static()
        self._build_gui()

    @property
    def port(self) -> int:
        """The loopback TCP port viser listens on (the console's proxy connects to it)."""
        return int(self.server.get_port())

    # -- static scene and the status text -------------------------------------------------

    def _build_static(self) -> None:
        s = self.server.scene
        s.set_up_direction("+z")
        # no shadow maps: cheaper rendering (laptops at the dive site, software WebGL)
        s.configure_default_lights(enabled=True, cast_shadow=False)
        s.add_box(
            "/water/surface",
            color=(60, 140, 220),
            dimensions=(60.0, 30.0, 0.002),
            opacity=0.25,
            position=(10.0, 0.0, 0.0),
            cast_shadow=False,
            receive_shadow=False,
        )
        s.add_box(
            "/water/seabed",
            color=(150, 130, 90),
            dimensions=(60.0, 30.0, 0.05),
            position=(10.0, 0.0, -5.025),
            cast_shadow=False,
        )
        self._handles["feeder"] = s.add_box(
            "/feeder", color=(230, 180, 30), dimensions=(0.4, 0.4, 0.3), position=(0, 0, 0.15)
        )

    def _build_gui(self) -> None:
        """Read-only text: no input of any kind (the console page has the commands)."""
        gui = self.server.gui
        # the share tunnel is refused anyway; no logo in the corner of a small box
        gui.configure_theme(show_share_button=False, show_logo=False)
        # the panel holds text only (the dashboard shows the same values): minimized, so that
        # it never covers the scene in the dashboard's box (half-resolution in software WebGL)
        # (viser's phone layout, below 576 px, is a bottom sheet instead: the dashboard never
        # gives the frame a window that narrow, static/js/viewer3d.js), in the bottom-left
        # corner, over the seabed: the V and the ROV are framed in the middle of the view
        gui.main_panel.float(x=8, y=-8, width=200)
        gui.main_panel.minimize()
        self._status_md = gui.add_markdown("**tetherctl** — waiting for the loop")
        gui.add_markdown("View only: command the feeder from the console page.")

    # -- drawing ---------------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        try:
            self.server.stop()
        except Exception:
            log.exception("stopping the viser server failed")

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            deadline += self.period_s
            try:
                snap = self.runtime.latest()
                if snap.seq != self._last_seq:
                    self._last_seq = snap.seq
                    self.draw(scene_geometry(snap), snap)
            except LookupError:
                pass
            except Exception:
                log.exception("3D view frame failed")
            now = time.monotonic()
            if deadline < now:
                deadline = now
            self._stop.wait(deadline - now)

    def frame_camera(self, g: SceneGeometry) -> CameraFrame:
        """The default camera from this scene (frame_scene): what a browser sees on load."""
        cam = frame_scene(g)
        ic = self.server.initial_camera
        ic.fov = cam.fov_rad
        ic.look_at = cam.look_at
        ic.position = cam.position
        self.camera = cam
        return cam

    def draw(self, g: SceneGeometry, snap: RuntimeSnapshot) -> None:
        s = self.server.scene
        h = self._handles
        cam = self.camera if self.camera is not None else self.frame_camera(g)
        tether_colour = (255, 170, 0) if g.estimated else (20, 20, 20)
        with self.server.atomic():
            pts = g.tether_points.astype(np.float32)
            if "tether" in h and len(h["tether"].points) == len(pts):
                h["tether"].points = pts
                h["tether"].color = tether_colour
            else:
                h["tether"] = s.add_spline_catmull_rom(
                    "/tether", points=pts, thickness=0.02, color=tether_colour
                )
            for i in range(2):
                key = f"buoy{i}"
                if key not in h:
                    h[key] = s.add_box(
                        f"/vsystem/buoy{i}",
                        color=(255, 140, 0),
                        dimensions=(0.047 * BODY_SCALE, 0.029 * BODY_SCALE, 0.029 * BODY_SCALE),
                    )
                h[key].position = tuple(g.buoys[i])
                h[key].visible = g.has_vsystem
            if "ballast" not in h:
                h["ballast"] = s.add_icosphere(
                    "/vsystem/ballast", radius=BODY_SCALE * 0.0125, color=(40, 40, 40)
                )
            h["ballast"].position = tuple(g.ballast)
            h["ballast"].visible = g.has_vsystem
            if "rov" not in h:
                h["rov"] = s.add_box("/rov", color=(30, 90, 200), dimensions=(0.46, 0.34, 0.25))
                h["rov_nose"] = s.add_arrows(
                    "/rov/heading",
                    points=np.array([[[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]], dtype=np.float32),
                    colors=(220, 30, 30),
                    shaft_radius=0.015,
                    head_radius=0.04,
                    head_length=0.08,
                )
            h["rov"].position = tuple(g.rov)
            h["rov"].wxyz = yaw_to_wxyz(g.rov_yaw_rad)
            h["feeder"].position = tuple(g.feeder + np.array([0.0, 0.0, 0.15]))
            if g.usv is not None:  # the hull under the feeder (issue 14)
                if "usv" not in h:
                    h["usv"] = s.add_box("/usv", color=(200, 200, 205), dimensions=(2.0, 1.0, 0.35))
                h["usv"].position = tuple(g.usv + np.array([0.0, 0.0, 0.05]))
                h["usv"].wxyz = yaw_to_wxyz(g.usv_yaw_rad)
                # the USV's wake (on the surface) and the ROV's track (at its depth)
                for name, where, colour in (
                    ("usv", g.usv, (240, 240, 245)),
                    ("rov", g.rov, (60, 120, 230)),
                ):
                    wake = self.wakes[name]
                    if wake.add(where) and len(wake.segments()):
                        segs = wake.segments().astype(np.float32)
                        key = f"{name}_wake"
                        if key in h:
                            h[key].remove()
                        h[key] = s.add_line_segments(
                            f"/wake/{name}", points=segs, colors=colour, thickness=0.03
                        )
            speed = float(np.linalg.norm(g.current_m_s))
            arrow = np.array(
                [[[0.0, 3.0, -0.5], [0.0, 3.0, -0.5] + g.current_m_s * (3.0 / max(speed, 0.1))]],
                dtype=np.float32,
            )
            if "current" not in h:
                h["current"] = s.add_arrows(
                    "/water/current", points=arrow, colors=(0, 200, 200), shaft_radius=0.03
                )
                h["current_label"] = s.add_label(
                    "/water/current_label", "current", position=(0, 3, -0.3)
                )
            h["current"].points = arrow
            h["current"].visible = speed > 1e-6
            h["current_label"].text = f"current {speed:.2f} m/s"
            h["current_label"].visible = speed > 1e-6
            b0, b1 = g.buoys[0], g.buoys[1]
            # the dimension line: ticks up from each buoy's top, the bar under the label
            top = np.array([0.0, 0.0, BUOY_HALF_HEIGHT_M])
            up = np.array([0.0, 0.0, max(cam.label_height_m, 0.05)])
            dim = np.array(
                [[b0 + top, b0 + top + up], [b1 + top, b1 + top + up],
                 [b0 + top + up * 0.6, b1 + top + up * 0.6]],
                dtype=np.float32,
            )  # fmt: skip
            if "gap_dim" not in h:
                h["gap_dim"] = s.add_line_segments(
                    "/vsystem/gap_dimension", points=dim, colors=(220, 30, 30), thickness=0.008
                )
                h["gap_label"] = s.add_label(
                    "/vsystem/gap_label",
                    "gap",
                    anchor="bottom-center",
                    font_size_mode="scene",
                    font_scene_height=max(cam.label_font_height_m, 0.02),
                )
            h["gap_dim"].points = dim
            h["gap_dim"].visible = g.has_vsystem
            h["gap_label"].visible = g.has_vsystem
            h["gap_label"].position = tuple(gap_label_anchor(g.buoys, cam.label_height_m))
            gap_txt = "gap ?" if g.gap_m is None else f"gap {g.gap_m:.3f} m"
            h["gap_label"].text = gap_txt + (" (estimated)" if g.estimated else "")
            if "title" not in h:
                h["title"] = s.add_label("/title", g.label, position=(0.0, 0.0, 1.0))
            h["title"].text = g.label
        self.frames += 1
        if self.frames % 10 != 1:  # the text panel needs no 30 Hz
            return
        st = snap.status
        self._status_md.content = (
            f"**{st.mode.value}** · length {st.length_m:.2f} m · "
            + ("gap ? " if st.gap_m is None else f"gap {st.gap_m:.3f} m ")
            + ("" if st.target_gap_m is None else f"(target {st.target_gap_m:.3f} m)")
        )
