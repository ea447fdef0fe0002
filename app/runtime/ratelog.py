"""Log lines at a bounded rate: at most one line per key and interval, the rest counted.

Overruns and link changes can happen at every tick (25 Hz); the log must say that they happen,
how often, and where things ended, without one line per tick. The newest suppressed line is
written when its interval has passed (:meth:`RateLimitedLog.flush`, called every tick), with
how many were folded into it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass
class _Key:
    last_s: float
    suppressed: int = 0
    pending: tuple[int, str, tuple[Any, ...]] | None = None


class RateLimitedLog:
    def __init__(
        self,
        logger: logging.Logger,
        interval_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.logger = logger
        self.interval_s = interval_s
        self.clock = clock
        self._keys: dict[str, _Key] = {}
        self._pending = 0

    def log(self, key: str, level: int, msg: str, *args: Any) -> None:
        now = self.clock()
        k = self._keys.get(key)
        if k is None or now - k.last_s >= self.interval_s:
            self._write(key, now, level, msg, args)
            return
        if k.pending is None:
            self._pending += 1
        k.suppressed += 1
        k.pending = (level, msg, args)

    def flush(self) -> None:
        """Write the newest suppressed line of every key whose interval has passed."""
        if not self._pending:
            return
        now = self.clock()
        for key, k in list(self._keys.items()):
            if k.pending is not None and now - k.last_s >= self.interval_s:
                level, msg, args = k.pending
                self._write(key, now, level, msg, args)

    def _write(self, key: str, now: float, level: int, msg: str, args: tuple[Any, ...]) -> None:
        k = self._keys.get(key)
        folded = k.suppressed if k is not None else 0
        if k is not None and k.pending is not None:
            self._pending -= 1
        if folded:
            msg += f" ({folded} more in the last {self.interval_s:g} s)"
        self.logger.log(level, msg, *args)
        self._keys[key] = _Key(last_s=now)
