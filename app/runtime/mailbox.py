"""The mailbox between the edges and the tick: queued operator commands, latest-value slots.

Operator commands are queued in order and drained by the next tick; each carries a future that
the tick resolves with the core's :class:`~controller.commands.CommandResult`. Simulation
controls (ROV command, trajectory start, water current) and configurations are latest-value
slots: a newer value replaces an older one that no tick has taken yet.

Thread-safe: the edges post from their event loop's thread, the tick drains from the loop's
own thread (``app.runtime.runtime``). Every structure here is guarded by a short lock (never
held across a call out), and a future is resolved on the event loop that owns it
(:func:`resolve`: ``loop.call_soon_threadsafe`` from another thread). Nothing blocks.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from dataclasses import dataclass
from typing import Generic, TypeVar

from controller.commands import CommandResult, OperatorCommand

T = TypeVar("T")


def _set_if_pending(future: asyncio.Future[T], value: T) -> None:
    if not future.done():
        future.set_result(value)


def resolve(future: asyncio.Future[T], value: T) -> None:
    """Give ``future`` its result from any thread: directly on the future's own event loop,
    through ``loop.call_soon_threadsafe`` from any other thread. A future that is already done
    (cancelled: its caller gave up) or whose loop is closed is left alone."""
    loop = future.get_loop()
    try:
        running: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        _set_if_pending(future, value)
        return
    with contextlib.suppress(RuntimeError):  # the loop is closed: nobody waits any more
        loop.call_soon_threadsafe(_set_if_pending, future, value)


@dataclass(slots=True)
class Pending:
    """One queued operator command and the future its tick resolves."""

    command: OperatorCommand
    future: asyncio.Future[CommandResult]


class Latest(Generic[T]):
    """A latest-value slot: ``put`` overwrites, ``take`` empties (thread-safe)."""

    __slots__ = ("_has", "_lock", "_value")

    def __init__(self) -> None:
        self._value: T | None = None
        self._has = False
        self._lock = threading.Lock()

    def put(self, value: T) -> None:
        with self._lock:
            self._value = value
            self._has = True

    def take(self) -> tuple[bool, T | None]:
        """(True, value) when a value was put since the last take, else (False, None)."""
        with self._lock:
            has, value = self._has, self._value
            self._has, self._value = False, None
        return has, value

    def swap(self, value: T) -> tuple[bool, T | None]:
        """Put ``value`` and return what it replaced, as :meth:`take` would have."""
        with self._lock:
            has, old = self._has, self._value
            self._value, self._has = value, True
        return has, old

    def withdraw(self, value: T) -> bool:
        """Empty the slot if it still holds ``value`` (the very object); True if it did. False
        means a taker already has it (or a newer value replaced it)."""
        with self._lock:
            if self._has and self._value is value:
                self._has, self._value = False, None
                return True
            return False


class Mailbox:
    """Operator commands for the next tick, answered by that tick (thread-safe)."""

    def __init__(self) -> None:
        self._pending: list[Pending] = []
        self._lock = threading.Lock()

    def post(self, command: OperatorCommand) -> asyncio.Future[CommandResult]:
        """Queue ``command`` for the next tick; the returned future (on the caller's running
        event loop) gets its answer."""
        future: asyncio.Future[CommandResult] = asyncio.get_running_loop().create_future()
        with self._lock:
            self._pending.append(Pending(command, future))
        return future

    def withdraw(self, future: asyncio.Future[CommandResult]) -> bool:
        """Take back the command of ``future`` if no tick has drained it yet (True). False: a
        tick has it, so its answer is on the way."""
        with self._lock:
            for i, item in enumerate(self._pending):
                if item.future is future:
                    del self._pending[i]
                    return True
        return False

    def drain(self) -> list[Pending]:
        """Everything queued since the last drain, oldest first (called every tick)."""
        with self._lock:
            pending, self._pending = self._pending, []
        return [p for p in pending if not p.future.cancelled()]

    def __len__(self) -> int:
        with self._lock:
            return len(self._pending)

    @staticmethod
    def answer(pending: list[Pending], results: tuple[CommandResult, ...]) -> None:
        """Resolve each pending future with the result for its command.

        Results are matched to commands by identity first, then by position; a command the
        core did not answer is refused rather than left hanging.
        """
        unmatched = list(results)
        for item in pending:
            result = next((r for r in unmatched if r.command is item.command), None)
            if result is None:
                result = next((r for r in unmatched if r.command == item.command), None)
            if result is not None:
                unmatched.remove(result)
            else:
                result = CommandResult(item.command, False, "the controller gave no answer")
            resolve(item.future, result)

    @staticmethod
    def refuse(pending: list[Pending], reason: str, t_s: float) -> None:
        """Answer every pending command with a refusal (the tick that drained them failed)."""
        for item in pending:
            resolve(item.future, CommandResult(item.command, False, reason, t_s))
