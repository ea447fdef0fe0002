"""`create_app(settings)`: the FastAPI console and the lifespan that owns the runtime.

The lifespan builds and starts the runtime (simulated plant or hardware rig) and the console's
mission runner, mounts the /sim routes for a simulated plant, re-applies the persisted
controller configuration, starts the viser 3D view (loopback, internal port, proxied under
/viewer by `app.api.viewer`) and the lease watchdog; on exit it cancels an active mission and
stops the view and the runtime, which leaves the feeder in hold. Run it with ONE uvicorn
worker: the process owns the hardware.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import importlib.metadata
import logging
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from starlette.routing import BaseRoute

from app.api import errors, viewer
from app.api.auth import AuditLog, ControlLease, Principal, Role, TokenAuthority
from app.api.deps import Callers, ConfigStore, Console
from app.api.edge import EdgeGuard, EdgePolicy
from app.api.routes import commands, lease, missions, recordings, replay, sim, status
from app.api.routes import config as config_routes
from app.api.settings import Settings
from app.api.users import USERS_FILE, UserStore
from app.api.ws import router as ws_router
from app.missions.runner import MissionRunner
from app.recording.recorder import recorder_for
from app.recording.wiring import RecordedRuntime, recorder_of
from app.runtime.api import RuntimeAPI
from controller.commands import Stop
from controller.config import ControllerConfig

if TYPE_CHECKING:  # pragma: no cover - typing only (loaded when the lifespan needs them)
    from app.scene3d import SceneView
    from controller.params import VSystemParams
    from controller.vsystem import GapSpeedTable

log = logging.getLogger(__name__)

RuntimeFactory = Callable[[Settings], RuntimeAPI]


def packaged_static_dir() -> Path:
    """The dashboard: ``app/static`` of an installed wheel (setup.py maps static/ there), or
    the repository's static/ in a source checkout (editable install)."""
    app_dir = Path(__file__).resolve().parents[1]
    installed = app_dir / "static"
    return installed if installed.is_dir() else app_dir.parent / "static"


STATIC_DIR = packaged_static_dir()
LEASE_WATCH_PERIOD_S = 0.25
PROJECT_URL = "https://github.com/tetherctl/tetherctl"  # BlueOS's link to the project's page
BLUEOS_SERVICE: dict[str, str | bool] = {
    "name": "tetherctl",
    "description": "Automatic tether payout with a buoy-ballast V-system: gap, length, release",
    "icon": "mdi-cable-data",
    "company": "tetherctl developers",
    "version": importlib.metadata.version("tetherctl"),
    "webpage": PROJECT_URL,
    "api": "/docs",
    # the dashboard uses relative URLs only: BlueOS may serve it under its proxy path
    "works_in_relative_paths": True,
}


def default_runtime_factory(settings: Settings) -> RuntimeAPI:
    """The simulated plant, or the hardware rig described by `settings.rig_config` (serial
    feeder board, ArduSub, flex sensor: ``app.runtime.factory.build_hardware_runtime``), in a
    process of its own or in a thread (`settings.loop_isolation`)."""
    from app.runtime import factory
    from app.runtime.clock import RealTimeClock
    from app.runtime.process import ProcessRuntime

    spin_s, rt_priority = settings.loop_spin_s, settings.loop_rt_priority
    process = settings.loop_isolation == "process"
    if settings.plant == "hardware":
        if settings.rig_config is None or not settings.rig_config.exists():
            runtime = factory.build_unconfigured_runtime(
                settings.rig_config,
                loop_hz=settings.loop_hz,
                clock=RealTimeClock(spin_s=spin_s),
            )
            log.warning("%s", runtime.setup_required)
            return runtime
        data_dir = settings.data_dir  # the deployed length survives restarts there (issue 20)
        if process:
            return factory.spawn_hardware_runtime(
                settings.rig_config, spin_s=spin_s, rt_priority=rt_priority, data_dir=data_dir
            )
        return factory.build_hardware_runtime(
            settings.rig_config,
            clock=RealTimeClock(spin_s=spin_s),
            rt_priority=rt_priority,
            data_dir=data_dir,
        )
    scenario = factory.demo_scenario(with_usv=settings.sim_usv)
    table = cached_gap_table(scenario.vsystem, settings.data_dir / "cache")
    recipe = factory.SimRecipe(
        scenario=scenario,
        seed=settings.sim_seed,
        loop_hz=settings.loop_hz,
        spin_s=spin_s,
        gap_table=table,
        rt_priority=rt_priority,
    )
    # the same recipe in a process of its own (spawn_sim_runtime) or here, in a thread
    return ProcessRuntime(recipe) if process else recipe()


def cached_gap_table(vsystem: VSystemParams, cache_dir: Path) -> GapSpeedTable:
    """The steady-state gap/speed table (Section 2.3, about 0.5 s to solve) cached as JSON,
    keyed by the V-system parameters and the model's source, so start-ups after the first are
    faster. A missing, stale or unreadable cache is simply recomputed."""
    import hashlib
    import json

    import controller.vsystem as model

    key = hashlib.sha256(repr(vsystem).encode() + Path(model.__file__).read_bytes()).hexdigest()[
        :16
    ]
    path = cache_dir / f"gap-table-{key}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return model.GapSpeedTable(tuple(data["speeds_m_s"]), tuple(data["gaps_m"]))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    table = model.GapSpeedTable.from_model(vsystem)
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        payload = {"speeds_m_s": list(table.speeds_m_s), "gaps_m": list(table.gaps_m)}
        tmp.write_text(json.dumps(payload), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        log.warning("could not cache the gap table in %s: %s", cache_dir, exc)
    return table


async def _apply_persisted_config(console: Console, config_type: type[ControllerConfig]) -> None:
    store = console.config_store
    try:
        version, data = store.load()
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("ignoring unreadable %s: %s", store.path, exc)
        return
    store.version = version
    if data is None:
        return
    try:
        config = config_routes.validate_config(config_type, data, console.runtime.config())
    except ValueError as exc:  # the rules of PUT /config, one line
        log.warning("ignoring invalid persisted config (version %d): %s", version, exc)
        return
    result = await console.runtime.update_config(config)
    if not result.accepted:
        log.warning("persisted config (version %d) refused: %s", version, result.reason)


async def _lease_watchdog(console: Console) -> None:
    """Release a lease whose websocket went silent and put the feeder in hold."""
    while True:
        await asyncio.sleep(LEASE_WATCH_PERIOD_S)
        expired = console.lease.expire()
        if expired is None:
            continue
        who = Principal(Role.OPERATOR, expired.session, expired.name)
        audit = console.audit.arecord
        reason = f"lease of {expired.name} expired (silent > {console.lease.timeout_s:g} s)"
        try:
            result = await console.runtime.submit(Stop(source="lease-timeout"), 1.0)
            await audit(who, "lease.expired+stop", None, result.accepted, 200, reason)
        except Exception as exc:
            await audit(who, "lease.expired+stop", None, False, 503, f"{reason}: {exc}")


def _recorded(runtime: RuntimeAPI, settings: Settings) -> RuntimeAPI:
    """Wrap the runtime in the recorder (app.recording) unless disabled or already wrapped."""
    if not settings.record or isinstance(runtime, RecordedRuntime):
        return runtime
    return RecordedRuntime(runtime, recorder_for(runtime, settings.data_dir))


def mission_runner(runtime: RuntimeAPI, settings: Settings) -> MissionRunner:
    """The console's one mission runner: its events go into the recording, and a manual
    command pauses it, when the runtime is recorded (:class:`RecordedRuntime`)."""
    recorder = recorder_of(runtime)

    def sink(kind: str, payload: dict[str, object], t_s: float | None) -> None:
        if recorder is not None:
            recorder.record_event(kind, payload, source="mission", t_s=t_s)

    runner = MissionRunner(runtime, on_event=sink, command_timeout_s=settings.command_timeout_s)
    if isinstance(runtime, RecordedRuntime):
        runtime.command_listeners.append(runner.notify_manual_command)
    return runner


def _include(app: FastAPI, router: APIRouter) -> list[BaseRoute]:
    """Mount ``router`` under /api/v1 for one lifespan; returns what :func:`_remove` takes
    away again (the OpenAPI document follows: FastAPI rebuilds it when the routes change)."""
    before = len(app.router.routes)
    app.include_router(router, prefix="/api/v1")
    return app.router.routes[before:]


def _remove(app: FastAPI, routes: list[BaseRoute]) -> None:
    """The routes of :func:`_include` gone (404), and from the OpenAPI document."""
    if routes:
        app.router.routes[:] = [r for r in app.router.routes if all(r is not x for x in routes)]
        app.openapi_schema = None


def create_app(
    settings: Settings | None = None,
    runtime_factory: RuntimeFactory | None = None,
    extra_routers: Sequence[APIRouter] = (),
) -> FastAPI:
    """The console app; `runtime_factory(settings)` builds the runtime in the lifespan, which
    also mounts the /sim routes while that runtime has simulation controls (`runtime.sim`);
    `extra_routers` are mounted under /api/v1 (they may use `app.api.deps`)."""
    settings = (settings or Settings()).with_tokens()
    factory = runtime_factory or default_runtime_factory
    config_type = ControllerConfig
    assert settings.operator_token is not None and settings.viewer_token is not None
    tokens = TokenAuthority(
        settings.operator_token.get_secret_value(),
        settings.viewer_token.get_secret_value(),
        UserStore(settings.data_dir / USERS_FILE),
    )
    policy = EdgePolicy.build(
        hosts=[*settings.allowed_hosts, settings.host],
        origins=settings.allowed_origins,
        frame_ancestors=settings.frame_ancestors,
        token_ok=lambda token: tokens.identify(token) is not None,
    )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        from app.runtime.factory import UnconfiguredRuntime  # not at import: it loads the plant

        built = factory(settings)
        runtime = _recorded(built, settings)
        console = Console(
            setup_required=built.setup_required if isinstance(built, UnconfiguredRuntime) else None,
            settings=settings,
            runtime=runtime,
            callers=Callers(tokens),
            lease=ControlLease(settings.lease_timeout_s),
            audit=AuditLog(settings.data_dir / "audit.jsonl"),
            config_store=ConfigStore(settings.data_dir / "controller-config.json"),
            missions=mission_runner(runtime, settings),
        )
        scene: SceneView | None = None
        watchdog: asyncio.Task[None] | None = None
        sim_routes: list[BaseRoute] = []
        await runtime.start()
        try:
            if runtime.sim is not None:  # a hardware console has no /sim routes at all
                sim_routes = _include(app, sim.router)
            await _apply_persisted_config(console, config_type)
            if settings.viewer_enabled:
                from app.scene3d import SceneView

                # loopback only, internal port: browsers come through the /viewer proxy
                scene = SceneView(runtime, settings.viewer_port, settings.scene_rate_hz)
                scene.start()
            watchdog = asyncio.create_task(_lease_watchdog(console), name="lease-watchdog")
            app.state.console = console
            app.state.scene = scene
            # the start-up heap (plant, kernels, 3D view, web app) out of the collector's way:
            # a full collection holds the GIL, which the loop's thread shares (docs/runtime.md)
            gc.collect()
            gc.freeze()
            yield
        finally:
            app.state.console = None
            app.state.scene = None
            _remove(app, sim_routes)
            with contextlib.suppress(Exception):  # an active mission cancelled: feeder to hold
                await console.missions.close()
            if watchdog is not None:
                watchdog.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await watchdog
            if scene is not None:
                scene.stop()
            await runtime.stop()  # feeder to hold, drivers closed

    app = FastAPI(
        title="tetherctl operator console",
        version="1",
        description=(
            "Automatic payout and haul-in of an ROV tether with a buoy-ballast V-system "
            "(Tortorici et al., JMSE 2024). Bearer tokens: operator (commands) and viewer "
            "(read only); commands other than STOP need the control lease."
        ),
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.console = None  # the lifespan's Console while it runs (app.api.deps.console_of)
    app.state.scene = None  # the 3D view while it runs (app.api.viewer)
    app.add_middleware(EdgeGuard, policy=lambda: policy)  # outermost: before any body is read
    errors.install(app)
    api = APIRouter(prefix="/api/v1")
    api.include_router(status.router)
    api.include_router(commands.router)
    api.include_router(lease.router)
    api.include_router(config_routes.build_router(config_type))
    api.include_router(ws_router)
    app.include_router(api)
    app.include_router(viewer.router)  # /api/v1/viewer/ticket and the /viewer proxy
    app.state.viewer_door = viewer.ViewerDoor()

    for router in (recordings.router, replay.router, missions.router, *extra_routers):
        app.include_router(router, prefix="/api/v1")  # before the static files

    @app.get("/register_service", include_in_schema=False)
    def _register_service() -> dict[str, str | bool]:
        """BlueOS's extension metadata: BlueOS polls it to list the console in its menu."""
        return BLUEOS_SERVICE

    # the dashboard: index at "/", assets under /static (a mount at "/" would shadow routers
    # that callers include after create_app)
    static_dir = settings.static_dir or STATIC_DIR
    if static_dir.is_dir():
        index = static_dir / "index.html"

        @app.get("/", include_in_schema=False)
        def _dashboard() -> FileResponse:
            return FileResponse(index, headers={"Cache-Control": "no-cache"})

        app.mount("/static", StaticFiles(directory=static_dir), name="static")
    return app
