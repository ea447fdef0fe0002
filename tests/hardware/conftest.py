"""Shared helpers for the real-link hardware tests (pty serial, UDP loopback)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from hardware.emulators.feeder_board import FeederBoardEmulator, PtyPort
from hardware.feeder_board import SerialFeederBoard


def wait_until(predicate: Callable[[], object], timeout_s: float = 3.0, what: str = "") -> None:
    """Poll ``predicate`` until true (no fixed sleeps); fail with ``what`` at the deadline."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.005)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_tcp_port() -> int:
    """A TCP port free now (a free UDP port may still be taken for TCP)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class UdpRouter:
    """A minimal mavlink-router: datagrams sent to :attr:`port` leave from one socket to
    ``destination``, so the vehicle's autopilot and companion computer reach tetherctl on one
    link, as through BlueOS's router (tetherctl accepts the vehicle from one link only)."""

    def __init__(self, destination: int) -> None:
        self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._rx.bind(("127.0.0.1", 0))
        self._rx.settimeout(0.05)
        self.port = int(self._rx.getsockname()[1])
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._destination = ("127.0.0.1", destination)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-router", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._rx.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            self._tx.sendto(data, self._destination)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._rx.close()
        self._tx.close()


@pytest.fixture
def pty_port(tmp_path: Path) -> Iterator[PtyPort]:
    port = PtyPort(link=tmp_path / "ttyFEEDER")
    yield port
    port.close()


@pytest.fixture
def board(pty_port: PtyPort) -> Iterator[FeederBoardEmulator]:
    emu = FeederBoardEmulator(pty_port).start()
    yield emu
    emu.stop()


@pytest.fixture
def driver(pty_port: PtyPort, board: FeederBoardEmulator) -> Iterator[SerialFeederBoard]:
    drv = SerialFeederBoard(pty_port.path, reconnect_min_s=0.02, reconnect_max_s=0.2)
    drv.open()
    yield drv
    drv.close()
