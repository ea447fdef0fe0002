"""`Publisher`: the newest snapshot, the per-tick observers and the conflated subscriptions.

The thread that publishes (the loop's thread, or the receiver thread of a
:class:`~app.runtime.process.ProcessRuntime`) calls :meth:`Publisher.emit`; observers are called
synchronously in that thread; subscriptions are read on the event loops of the edges and woken
there: directly when the publishing thread runs that loop (lock-step, inline), else with one
``loop.call_soon_threadsafe`` per loop per snapshot at most, and none while the previous one is
still pending (a stalled event loop does not pile up wake-ups). Nothing here blocks.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable

from app.runtime.api import RuntimeSnapshot, SubscriptionClosed

log = logging.getLogger(__name__)

Observer = Callable[[RuntimeSnapshot], None]


def running_loop() -> asyncio.AbstractEventLoop | None:
    """The event loop running in this thread, if any."""
    try:
        return asyncio.get_running_loop()
    except RuntimeError:
        return None


class Subscription:
    """Conflated stream: ``next()`` returns the newest snapshot newer than the last returned.

    Bound to the event loop it is read on (the one it was created on, or first awaited on)."""

    def __init__(self, publisher: Publisher, loop: asyncio.AbstractEventLoop | None) -> None:
        self._publisher = publisher
        self.loop = loop
        self._event = asyncio.Event()
        self._last_seq = -1
        self._closed = False
        self.delivered = 0

    def wake(self) -> None:
        """Wake a waiting ``next()``, from any thread."""
        loop = self.loop
        if loop is None:  # nobody has waited yet: next() reads the newest snapshot first
            return
        if loop is running_loop():
            self._event.set()
        else:
            with contextlib.suppress(RuntimeError):  # that loop is closed
                loop.call_soon_threadsafe(self._event.set)

    async def next(self) -> RuntimeSnapshot:
        if self.loop is None:
            self.loop = asyncio.get_running_loop()
        while True:
            if self._closed:
                raise SubscriptionClosed("subscription closed")
            snap = self._publisher.latest
            if snap is not None and snap.seq > self._last_seq:
                self._last_seq = snap.seq
                self.delivered += 1
                return snap
            self._event.clear()
            await self._event.wait()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._publisher.unsubscribe(self)
            self.wake()

    def __aiter__(self) -> Subscription:
        return self

    async def __anext__(self) -> RuntimeSnapshot:
        try:
            return await self.next()
        except SubscriptionClosed:
            raise StopAsyncIteration from None


class Publisher:
    """See the module docstring."""

    def __init__(self) -> None:
        self.latest: RuntimeSnapshot | None = None
        self.observers: list[Observer] = []
        self.observer_errors = 0
        self._lock = threading.Lock()
        self._subscribers: set[Subscription] = set()
        self._wakes_pending: set[asyncio.AbstractEventLoop] = set()
        self._closed = False

    def add_observer(self, observer: Observer) -> None:
        self.observers.append(observer)

    def subscribe(self) -> Subscription:
        sub = Subscription(self, running_loop())
        with self._lock:
            closed = self._closed
            if not closed:
                self._subscribers.add(sub)
        if closed:
            sub.close()
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            self._subscribers.discard(sub)

    def close(self) -> None:
        """Close every subscription (their readers see SubscriptionClosed); later ones are born
        closed."""
        with self._lock:
            self._closed = True
            subs = list(self._subscribers)
        for sub in subs:
            sub.close()

    def emit(self, snapshot: RuntimeSnapshot) -> None:
        """Publish ``snapshot``: newest value, observers (in this thread), wake-ups."""
        self.latest = snapshot
        for observer in tuple(self.observers):
            try:
                observer(snapshot)
            except Exception:
                self.observer_errors += 1
                if self.observer_errors <= 10 or self.observer_errors % 1000 == 0:
                    log.exception("snapshot observer failed (%d so far)", self.observer_errors)
        self._wake()

    def _wake(self) -> None:
        with self._lock:
            subs = tuple(self._subscribers)
        if not subs:
            return
        here = running_loop()
        others: set[asyncio.AbstractEventLoop] = set()
        for sub in subs:
            if sub.loop is None:
                continue
            if sub.loop is here:
                sub.wake()
            else:
                others.add(sub.loop)
        for loop in others:
            with self._lock:
                if loop in self._wakes_pending:
                    continue
                self._wakes_pending.add(loop)
            try:
                loop.call_soon_threadsafe(self._wake_on, loop)
            except RuntimeError:  # that loop is closed
                with self._lock:
                    self._wakes_pending.discard(loop)

    def _wake_on(self, loop: asyncio.AbstractEventLoop) -> None:
        """On ``loop``: wake its subscribers."""
        with self._lock:
            self._wakes_pending.discard(loop)
            subs = [s for s in self._subscribers if s.loop is loop]
        for sub in subs:
            sub.wake()
