"""`ProcessRuntime`: the real-time loop in a process of its own, behind the same `RuntimeAPI`.

Why a process (docs/runtime.md, "Isolation"): a thread of the web process still shares that
process's GIL. Whatever the web side runs in C without releasing it (``json.loads`` of a large
body, pydantic validation, JSON encoding for 200 websockets) delays the loop thread, and on a
loaded machine the GIL holder being preempted delays it further. A loop in its own process
shares nothing with the web side but the CPU.

The child process (forked from multiprocessing's fork server, :mod:`app.runtime.forkserver`:
nothing of the web side's, the heavy modules already imported) builds the
:class:`~app.runtime.runtime.Runtime` from a picklable *recipe*
(``app.runtime.factory.SimRecipe`` / ``HardwareRecipe``: the plant or the drivers are built,
and the numba kernels compiled, in the child) and runs it on its own thread.
The two processes talk over one ``multiprocessing`` pipe:

* parent -> child: ``(kind, id, *args)`` requests (start, submit, config, the sim controls
  (:class:`ProcessSim`), stop),
  read by a thread in the child and served on the child's event loop;
* child -> parent: every snapshot (an observer in the loop thread appends it to a bounded queue;
  a sender thread pickles and writes it, so a parent that does not read never blocks the loop),
  the replies to the requests, and the new configuration after an accepted one.

In the parent a receiver thread publishes the snapshots (:class:`~app.runtime.publish.Publisher`:
observers such as the recorder are called in that thread, subscriptions are woken on their event
loops) and resolves the requests' futures.

Fail-safes: the child ignores SIGINT (Ctrl-C in a terminal reaches the whole process group: the
parent decides); SIGTERM or the end of the pipe (the parent died) stops the runtime in the child,
which holds the feeder and closes the drivers. If the child dies, the parent says so in the log,
fails the pending requests and closes the subscriptions; on hardware the feeder board's own
watchdog then holds the feeder (no process is left that could write to it).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import gc
import itertools
import logging
import math
import signal
import threading
import time
from typing import TYPE_CHECKING, Any, Literal, Protocol

from app.runtime import forkserver
from app.runtime.api import LoopStats, RuntimeSnapshot, SimControlsAPI, sim_of
from app.runtime.publish import Observer, Publisher, Subscription
from app.runtime.runtime import ANSWER_GRACE_S, Runtime, set_thread_rt_priority
from controller.commands import CommandResult, OperatorCommand, SetTargets
from controller.signals import RovCommand

if TYPE_CHECKING:  # pragma: no cover - typing only
    from multiprocessing.connection import Connection

    from controller.config import ControllerConfig

log = logging.getLogger(__name__)

START_TIMEOUT_S = 900.0  # building the plant and compiling numba's kernels on a cold cache
STOP_TIMEOUT_S = 10.0
IPC_MARGIN_S = 2.0  # on top of a request's own timeout
SNAPSHOT_QUEUE = 4096  # snapshots the child keeps for a parent that does not read (2.7 min)
_CONFIG_MARKER = SetTargets(source="config")


class RuntimeRecipe(Protocol):
    """Picklable: called in the child to build the (not yet started) runtime."""

    def __call__(self) -> Runtime: ...


# -- the child --------------------------------------------------------------------------------


class _Outbox:
    """Child -> parent: replies (never dropped) and snapshots (bounded, oldest dropped), written
    by one sender thread so that nobody else ever blocks on the pipe."""

    def __init__(self, conn: Connection) -> None:
        self._conn = conn
        self._replies: collections.deque[tuple[Any, ...]] = collections.deque()
        self._snapshots: collections.deque[RuntimeSnapshot] = collections.deque()
        self._cv = threading.Condition()
        self._closed = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="tetherctl-ipc-out", daemon=True)
        self._thread.start()

    def reply(self, *message: Any) -> None:
        with self._cv:
            self._replies.append(message)
            self._cv.notify()

    def snapshot(self, snap: RuntimeSnapshot) -> None:
        """The runtime's observer (the loop thread): O(1), never blocks."""
        with self._cv:
            if len(self._snapshots) >= SNAPSHOT_QUEUE:
                self._snapshots.popleft()
                self.dropped += 1
            self._snapshots.append(snap)
            self._cv.notify()

    def close(self, timeout_s: float = 5.0) -> None:
        """Send what is queued, then end the sender thread."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._cv:
                while not (self._replies or self._snapshots or self._closed):
                    self._cv.wait()
                if self._replies:
                    item: Any = self._replies.popleft()
                elif self._snapshots:
                    item = ("snap", self._snapshots.popleft())
                else:  # closed and empty
                    return
            try:
                self._conn.send(item)
            except (OSError, EOFError):  # the parent is gone
                return
            except Exception:  # something that does not pickle: say so, keep going
                log.exception("could not send %s to the parent", item[0])


async def _serve(conn: Connection, runtime: Runtime) -> None:
    loop = asyncio.get_running_loop()
    out = _Outbox(conn)
    runtime.add_observer(out.snapshot)
    inbox: asyncio.Queue[tuple[Any, ...]] = asyncio.Queue()

    def read() -> None:
        while True:
            try:
                msg: tuple[Any, ...] = conn.recv()
            except (EOFError, OSError):
                msg = ("eof",)
            except Exception as exc:  # a request that does not unpickle
                log.error("unreadable request from the parent: %s", exc)
                continue
            loop.call_soon_threadsafe(inbox.put_nowait, msg)
            if msg[0] in ("eof", "stop"):
                return

    threading.Thread(target=read, name="tetherctl-ipc-in", daemon=True).start()
    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGTERM, inbox.put_nowait, ("eof",))
    tasks: set[asyncio.Task[None]] = set()
    stop_id: int | None = None
    while True:
        msg = await inbox.get()
        if msg[0] == "eof":  # the parent died or asked us to terminate: feeder to hold
            break
        if msg[0] == "stop":
            stop_id = msg[1]
            break
        task = asyncio.create_task(_handle(runtime, out, msg))
        tasks.add(task)
        task.add_done_callback(tasks.discard)
    await runtime.stop()  # hold, close, refuse what is queued
    if tasks:  # let the refused requests send their answers
        await asyncio.wait(tasks, timeout=STOP_TIMEOUT_S)
    if stop_id is not None:
        out.reply("reply", stop_id, True, None)
    out.close()


async def _handle(runtime: Runtime, out: _Outbox, msg: tuple[Any, ...]) -> None:
    kind, mid, args = msg[0], msg[1], msg[2:]
    try:
        value: Any = None
        if kind == "start":
            await runtime.start()
        elif kind == "submit":
            value = await runtime.submit(args[0], args[1])
        elif kind == "config":
            value = await runtime.update_config(args[0], args[1])
            if value.accepted:
                out.reply("config", runtime.config())
        elif kind in SIM_REQUESTS:
            await _sim_request(sim_of(runtime), kind, args)
        else:
            raise ValueError(f"unknown request {kind!r}")
    except Exception as exc:
        out.reply("reply", mid, False, exc)
        return
    out.reply("reply", mid, True, value)


SIM_REQUESTS = ("drive_rov", "start_trajectory", "set_current", "reset_sim", "inject_fault")


async def _sim_request(sim: SimControlsAPI, kind: str, args: tuple[Any, ...]) -> None:
    """One of the simulation's controls, asked for over the pipe."""
    if kind == "drive_rov":
        await sim.drive_rov(args[0])
    elif kind == "start_trajectory":
        await sim.start_trajectory(args[0])
    elif kind == "set_current":
        await sim.set_current(args[0])
    elif kind == "reset_sim":
        await sim.reset()
    else:
        await sim.inject_fault(args[0], args[1])


def _child_main(conn: Connection, recipe: RuntimeRecipe) -> None:
    """The child process: build the runtime, say what it is, serve until stopped."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    try:
        runtime = recipe()
        meta = {
            "plant_kind": runtime.plant_kind,
            "loop_hz": runtime.loop_hz,
            "config": runtime.config(),
            "sim": runtime.sim is not None,
        }
    except BaseException as exc:
        with contextlib.suppress(Exception):
            conn.send(("failed", exc))
        raise
    if runtime.rt_priority > 0:
        # every thread of this process (they inherit it) under SCHED_FIFO, one below the
        # loop's: whichever holds the GIL is never preempted by the machine's other processes,
        # so the loop thread never waits for a GIL holder that has no CPU. Their work is
        # bounded by the tick rate (one snapshot pickled per tick, the edges' requests).
        set_thread_rt_priority(max(1, runtime.rt_priority - 1))
    gc.collect()
    gc.freeze()  # the plant and the compiled kernels out of the collector's way
    conn.send(("ready", meta))
    asyncio.run(_serve(conn, runtime))


# -- the parent -------------------------------------------------------------------------------


def _settle(future: asyncio.Future[Any], ok: bool, value: Any) -> None:
    """Resolve ``future`` (on its own loop) from the receiver thread."""

    def settle() -> None:
        if future.done():
            return
        if ok:
            future.set_result(value)
        else:
            future.set_exception(
                value if isinstance(value, BaseException) else RuntimeError(str(value))
            )

    with contextlib.suppress(RuntimeError):  # that loop is closed
        future.get_loop().call_soon_threadsafe(settle)


class ProcessRuntime:
    """``ProcessRuntime(recipe)``: starts the child and waits until it has built the runtime
    (so ``plant_kind``, ``loop_hz`` and ``config()`` are known, as for a :class:`Runtime`);
    ``start()`` starts its clock. See the module docstring."""

    def __init__(
        self,
        recipe: RuntimeRecipe,
        *,
        start_timeout_s: float = START_TIMEOUT_S,
        name: str = "tetherctl-runtime",
    ) -> None:
        ctx = forkserver.context()
        parent_conn, child_conn = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(
            target=_child_main, args=(child_conn, recipe), name=name, daemon=True
        )
        self._proc.start()
        child_conn.close()
        self._conn = parent_conn
        deadline = time.monotonic() + start_timeout_s
        msg: tuple[Any, ...] | None = None
        with contextlib.suppress(EOFError, OSError):  # EOF: the child died while starting
            while time.monotonic() < deadline and self._proc.is_alive():
                if parent_conn.poll(0.1):
                    msg = parent_conn.recv()
                    break
            if msg is None and parent_conn.poll(0):
                msg = parent_conn.recv()
        if msg is None or msg[0] != "ready":
            self._proc.terminate()
            self._proc.join(5.0)
            parent_conn.close()
            if msg is not None and msg[0] == "failed" and isinstance(msg[1], BaseException):
                raise msg[1]
            raise RuntimeError(
                f"the runtime process did not start (exit code {self._proc.exitcode}); a script "
                "that builds one must guard its entry point with if __name__ == '__main__'"
            )
        meta: dict[str, Any] = msg[1]
        self.plant_kind: Literal["sim", "hardware"] = meta["plant_kind"]
        self.loop_hz: float = meta["loop_hz"]
        self._config: ControllerConfig = meta["config"]
        self.sim: ProcessSim | None = ProcessSim(self) if meta["sim"] else None
        self._pub = Publisher()
        self._observers = self._pub.observers  # as Runtime's (benchmarks remove from it)
        self._pending: dict[int, asyncio.Future[Any]] = {}
        self._pending_lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._ids = itertools.count(1)
        self._started = False
        self._stopped = False
        self._dead = False
        self._receiver = threading.Thread(
            target=self._receive, name="tetherctl-ipc-receiver", daemon=True
        )
        self._receiver.start()

    # -- plumbing -----------------------------------------------------------------------------

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def _receive(self) -> None:
        while True:
            try:
                msg: tuple[Any, ...] = self._conn.recv()
            except (EOFError, OSError):
                break
            except Exception:
                log.exception("unreadable message from the runtime process")
                continue
            kind = msg[0]
            if kind == "snap":
                self._pub.emit(msg[1])
            elif kind == "reply":
                with self._pending_lock:
                    future = self._pending.pop(msg[1], None)
                if future is not None:
                    _settle(future, msg[2], msg[3])
            elif kind == "config":
                self._config = msg[1]
        self._dead = True
        if not self._stopped:
            log.critical(
                "the runtime process died (exit code %s): no loop runs; on hardware the feeder "
                "board's watchdog holds the feeder",
                self._proc.exitcode,
            )
        with self._pending_lock:
            pending, self._pending = list(self._pending.values()), {}
        for future in pending:
            _settle(future, False, RuntimeError("the runtime process is gone"))
        self._pub.close()

    def _send(self, message: tuple[Any, ...]) -> None:
        with self._send_lock:
            self._conn.send(message)

    async def _call(self, kind: str, *args: Any, timeout_s: float) -> Any:
        """One request to the child and its answer (its exception re-raised here)."""
        if self._dead:
            raise RuntimeError("the runtime process is gone")
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        mid = next(self._ids)
        with self._pending_lock:
            self._pending[mid] = future
        try:
            self._send((kind, mid, *args))
            return await asyncio.wait_for(future, timeout_s)
        finally:
            with self._pending_lock:
                self._pending.pop(mid, None)

    # -- lifecycle ----------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self._started and not self._stopped and not self._dead and self._proc.is_alive()

    async def start(self) -> None:
        """Start the child's clock; returns once its first snapshot is here. Idempotent."""
        if self._stopped:
            raise RuntimeError("this runtime was stopped; build a new one")
        if self._started:
            return
        await self._call("start", timeout_s=START_TIMEOUT_S)
        self._started = True
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while self._pub.latest is None and not self._dead and time.monotonic() < deadline:
            await asyncio.sleep(0.002)

    async def stop(self) -> None:
        """Feeder to hold, loop stopped, drivers closed, child ended. Idempotent; never raises."""
        if self._stopped:
            return
        self._stopped = True
        if not self._dead:
            try:
                await self._call("stop", timeout_s=STOP_TIMEOUT_S)
            except Exception as exc:
                log.error("the runtime process did not confirm its stop: %s", exc)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while self._proc.is_alive() and time.monotonic() < deadline:
            await asyncio.sleep(0.005)
        if self._proc.is_alive():  # SIGTERM: the child holds the feeder and exits
            self._proc.terminate()
            deadline = time.monotonic() + STOP_TIMEOUT_S
            while self._proc.is_alive() and time.monotonic() < deadline:
                await asyncio.sleep(0.005)
        if self._proc.is_alive():
            log.error("the runtime process ignored SIGTERM: killed")
            self._proc.kill()
        self._proc.join(1.0)
        with contextlib.suppress(OSError):
            self._conn.close()
        self._pub.close()

    async def run_ticks(self, n: int) -> RuntimeSnapshot:
        raise RuntimeError("a process runtime runs in real time: use an in-process Runtime")

    # -- the edges' view ----------------------------------------------------------------------

    def latest(self) -> RuntimeSnapshot:
        snap = self._pub.latest
        if snap is None:
            raise LookupError("no tick has run yet: start the runtime first")
        return snap

    def loop_stats(self) -> LoopStats:
        """The loop's statistics as of the newest snapshot (refreshed once a second)."""
        return self.latest().loop

    def subscribe(self) -> Subscription:
        return self._pub.subscribe()

    def add_observer(self, observer: Observer) -> None:
        """Called with every snapshot in the receiver thread (not the loop's: the loop is in
        the other process); like in-process observers it must not block."""
        self._pub.add_observer(observer)

    def config(self) -> ControllerConfig:
        return self._config

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        """As :meth:`Runtime.submit`: the child queues it for its next tick and answers."""
        if not math.isfinite(timeout_s) or timeout_s <= 0.0:
            raise ValueError(f"timeout_s must be a finite number > 0, got {timeout_s!r}")
        if self._stopped or self._dead or not self._started:
            snap = self._pub.latest
            return CommandResult(
                command, False, "runtime is not running", snap.t_s if snap else 0.0
            )
        result: CommandResult = await self._call(
            "submit", command, timeout_s, timeout_s=timeout_s + ANSWER_GRACE_S + IPC_MARGIN_S
        )
        return result

    async def update_config(
        self, config: ControllerConfig, timeout_s: float = 1.0
    ) -> CommandResult:
        if self._stopped or self._dead or not self._started:
            return CommandResult(_CONFIG_MARKER, False, "runtime is not running")
        result: CommandResult = await self._call(
            "config", config, timeout_s, timeout_s=timeout_s + ANSWER_GRACE_S + IPC_MARGIN_S
        )
        return result


class ProcessSim:
    """``ProcessRuntime.sim``: the child's simulation controls over the pipe (the same
    :class:`~app.runtime.api.SimControlsAPI`; the child answers each request)."""

    def __init__(self, runtime: ProcessRuntime) -> None:
        self._runtime = runtime

    async def _ask(self, kind: str, *args: Any, timeout_s: float = 3.0) -> None:
        await self._runtime._call(kind, *args, timeout_s=IPC_MARGIN_S + timeout_s)

    async def drive_rov(self, command: RovCommand) -> None:
        await self._ask("drive_rov", command)

    async def start_trajectory(self, name: str) -> None:
        await self._ask("start_trajectory", name)

    async def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        await self._ask("set_current", current_m_s)

    async def reset(self) -> None:
        await self._ask("reset_sim", timeout_s=15.0)

    async def inject_fault(self, name: str, duration_s: float) -> None:
        await self._ask("inject_fault", name, duration_s)
