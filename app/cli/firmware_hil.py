"""``scripts/firmware.sh hil``: the whole loop closed through the real firmware (issue 13).

    python -m app.cli.firmware_hil --trajectory linear --json

One process here runs the simulated plant (real time), the fake ArduSub on UDP (ROV + flex
sensor of that plant) and the simavr harness with ``feeder_board.elf``, whose motor pins drive
the plant's feeder and whose encoder pins the plant's wheel drives. ``tetherctl serve --config``
runs in its own process, exactly as on a rig: serial driver on the harness's pty, MAVLink on
UDP; the console's REST API puts it in gap mode. After the trajectory the serve process is
stopped (SIGSTOP: a hung host) and the board's watchdog trip is timed on the MCU's clock.

Printed (one JSON line with ``--json``): ``in_band`` (share of the run's ticks with the plant's
true gap within ±0.15 m of the target, as tests/hardware/test_e2e_links.py computes it),
per-phase shares, ``watchdog_ms`` (last CMD byte at the UART -> BRAKE pin, MCU clock) and
``watchdog_recovery_ms``, loop overruns and jitter, the RX ring's peak fill and drops, the
harness's largest lag behind the wall clock, and the firmware's flash/RAM use.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import secrets
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np

from hardware.firmware.hil.board import ELF, HARNESS, ROOT, start_plant_board

IN_BAND_M = 0.15
PHASES = (("lead_in", 0, 5), ("forward", 5, 20), ("stop", 20, 25), ("backward", 25, 35),
          ("tail", 35, 41))  # fmt: skip


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Console:
    """The serve process's REST API (stdlib only)."""

    def __init__(self, port: int, operator: str, viewer: str) -> None:
        self.base = f"http://127.0.0.1:{port}/api/v1"
        self.operator = operator
        self.viewer = viewer

    def call(
        self, method: str, path: str, body: Any = None, *, operator: bool = False
    ) -> tuple[int, Any]:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method)
        req.add_header("Authorization", f"Bearer {self.operator if operator else self.viewer}")
        req.add_header("X-Tether-Session", "firmware-hil")
        if data is not None:
            req.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status, json.loads(r.read() or b"null")
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read() or b"null")

    def state(self) -> dict[str, Any]:
        code, s = self.call("GET", "/state", operator=True)  # the operator's poll keeps the lease
        if code != 200:
            raise RuntimeError(f"GET /state: {code} {s}")
        return dict(s)


def _wait(predicate: Any, timeout_s: float, what: str, poll_s: float = 0.05) -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            value = predicate()
        except (OSError, RuntimeError):
            value = None
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(poll_s)


def rig_toml(tmp: Path, board_path: str, udp_port: int, scenario: Any) -> Path:
    from app.cli.calibrate import calibration_toml
    from controller.sensing import plant_flex_calibration

    cal = tmp / "flex-calibration.toml"
    cal.write_text(calibration_toml(plant_flex_calibration(), "the simulated plant"))
    f = scenario.feeder
    rig = tmp / "rig.toml"
    rig.write_text(
        f'[feeder]\nport = "{board_path}"\nwheel_radius_m = {f.wheel_radius_m}\n'
        f"ticks_per_rev = {int(f.ticks_per_rev)}\nmax_line_speed_m_s = {f.max_line_speed_m_s}\n\n"
        f'[vehicle]\nmavlink = "udpin:127.0.0.1:{udp_port}"\n\n'
        f'[flex]\nsource = "mavlink"\ncalibration = "{cal}"\n\n'
        f"[controller]\nloop_hz = 25\ninitial_length_m = {scenario.deployed_length_m}\n"
    )
    return rig


def in_band(truth_csv: Path, ticks: list[tuple[float, float]], duration_s: float) -> dict[str, Any]:
    """The share of ticks whose true gap (the plant's, interpolated to the tick's monotonic
    time) is within IN_BAND_M of the target, over the trajectory (its own time axis)."""
    with truth_csv.open() as fh:
        log = [r for r in csv.DictReader(fh) if r["schedule_t_s"] and r["true_gap_m"]]
    mono = np.array([float(r["monotonic_s"]) for r in log])
    sched = np.array([float(r["schedule_t_s"]) for r in log])
    gap = np.array([float(r["true_gap_m"]) for r in log])
    a = np.array(ticks, dtype=float)
    a = a[(a[:, 0] >= mono[0]) & (a[:, 0] <= mono[-1])]
    t_traj = np.interp(a[:, 0], mono, sched)
    keep = t_traj <= duration_s
    err = np.abs(np.interp(a[:, 0], mono, gap) - a[:, 1])[keep]
    t_traj = t_traj[keep]
    inside = np.where(np.isfinite(err), err <= IN_BAND_M, False)
    phases = {n: round(float(inside[(t_traj >= lo) & (t_traj < hi)].mean()), 4)
              for n, lo, hi in PHASES}  # fmt: skip
    return {"in_band": round(float(inside.mean()), 4), "phases": phases, "ticks": len(err)}


def recorded_ticks(db: Path) -> list[tuple[float, float]]:
    con = sqlite3.connect(db)
    try:
        run = con.execute("SELECT run_id FROM ticks ORDER BY t_s DESC LIMIT 1").fetchone()
        rows = con.execute(
            "SELECT t_s, target_gap_m FROM ticks WHERE run_id = ? ORDER BY t_s", (run[0],)
        ).fetchall()
    finally:
        con.close()
    return [(float(t), math.nan if g is None else float(g)) for t, g in rows]


def run(
    trajectory: str, elf: Path, harness: Path, seed: int = 0, log_dir: Path | None = None
) -> dict[str, Any]:
    from controller.trajectories import TRAJECTORIES

    t_start = time.monotonic()
    traj = TRAJECTORIES[trajectory]
    # the board, the vehicle and the topside computer are three machines on a rig; here they
    # share a CPU with whatever else runs: ask for a little more than a fair share (nice -5,
    # like the harness) so that the figures are the loop's, not the machine's load. The lag
    # of the emulated MCU behind the wall clock is measured and reported either way.
    priority = os.getpriority(os.PRIO_PROCESS, 0)
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, min(-5, priority))
    try:
        return _run(traj, elf, harness, seed, log_dir, t_start)
    finally:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, priority)  # as it was (e.g. in a test session)


def _run(
    traj: Any, elf: Path, harness: Path, seed: int, log_dir: Path | None, t_start: float
) -> dict[str, Any]:
    from hardware.emulators.world import build_emulators

    tmp_ctx = tempfile.TemporaryDirectory(prefix="firmware-hil-")
    tmp = log_dir if log_dir is not None else Path(tmp_ctx.name)
    tmp.mkdir(parents=True, exist_ok=True)
    udp = _free_port(socket.SOCK_DGRAM)
    truth = tmp / "truth.csv"
    emus = build_emulators(
        feeder=False, rov_url=f"udpout:127.0.0.1:{udp}", use_plant=True, seed=seed,
        truth_csv=truth,
    )  # fmt: skip
    world = emus.world
    if world is None:
        raise RuntimeError("hardware.sim is not part of this build")
    emus.start()
    board, coupling = start_plant_board(world, elf, harness)
    proc: subprocess.Popen[bytes] | None = None
    result: dict[str, Any] = {"trajectory": traj.name}
    try:
        rig = rig_toml(tmp, board.path, udp, world.plant.scenario)
        port = _free_port(socket.SOCK_STREAM)
        op, vw = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        env = dict(os.environ, TETHER_OPERATOR_TOKEN=op, TETHER_VIEWER_TOKEN=vw)
        serve_log = (tmp / "serve.log").open("wb")
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli.main", "serve", "--config", str(rig), "--no-viewer",
             "--port", str(port), "--data-dir", str(tmp / "data")],
            cwd=ROOT, env=env, stdout=serve_log, stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: the console and its loop's process
        )  # fmt: skip
        console = Console(port, op, vw)

        def ready() -> bool:
            s = console.state()
            ages = s["ages"]
            return all(ages[k] is not None for k in ("feeder_s", "vehicle_s", "flex_s")) and not [
                a for a in s["alarms"] if a["code"] == "feeder_fault"
            ]

        _wait(ready, 60.0, "tetherctl serve with feedback from the firmware and the ROV", 0.2)
        # a fresh data directory: no length was saved, so it starts unproven (issue 20); the
        # operator confirms the rig's initial length, as at the start of a first dive
        code, answer = console.call("POST", "/length/reference", {"confirm": True}, operator=True)
        if code != 200:
            raise RuntimeError(f"POST /length/reference: {code} {answer}")
        code, answer = console.call("PUT", "/mode", {"mode": "gap"}, operator=True)
        if code != 200:
            raise RuntimeError(f"PUT /mode gap: {code} {answer}")
        board.history = []  # every state line of the trajectory: the harness's lag behind time
        world.start_schedule(traj.command_at)
        t_end = time.monotonic() + traj.duration_s + 0.5
        while time.monotonic() < t_end:
            time.sleep(0.5)
            last = console.state()
        result["loop_overruns"] = last["loop"]["overruns"]
        result["loop_jitter_p99_ms"] = round(last["loop"]["period_jitter_p99_ms"], 2)
        result["feeder_frames_bad"] = last["links"]["feeder"]["frames_bad"]
        lags = np.array([h.lag_us for h in board.history], dtype=float) / 1000.0
        board.history = None
        result["sim_lag_trajectory_ms"] = {
            "p50": round(float(np.percentile(lags, 50)), 1),
            "p99": round(float(np.percentile(lags, 99)), 1),
            "max": round(float(lags.max()), 1),
            "share_over_20ms": round(float((lags > 20.0).mean()), 4),
        }
        # the figures stand for a real board only if the MCU kept (near) real time
        result["realtime_ok"] = bool(np.percentile(lags, 99) < 20.0)

        # the host hangs: its board's watchdog must stop the motor by itself
        # (mid-payout, so the motor is driven when the host stops: length mode, +0.5 m)
        target = round(last["length_m"] + 0.5, 3)
        code, answer = console.call(
            "PUT", "/mode", {"mode": "length", "target_length_m": target}, operator=True
        )
        if code != 200:
            raise RuntimeError(f"PUT /mode length: {code} {answer}")
        _wait(
            lambda: (st := board.state) is not None and st.brake == 0 and st.duty > 0,
            5.0,
            "the motor driven",
        )
        rises = len(board.brake_rises)
        # the whole host: the console and the loop's own process (a process group of its own)
        os.killpg(proc.pid, signal.SIGSTOP)
        try:
            st = board.wait_state(lambda s: len(board.brake_rises) > rises, 5.0, "watchdog trip")
        finally:
            resumed = board.state
            os.killpg(proc.pid, signal.SIGCONT)
        result["watchdog_ms"] = round((st.brake_rise_us - st.last_cmd_us) / 1000.0, 3)
        rise_us = st.brake_rise_us
        # the host resumes: it sees WATCHDOG (FEEDER_FAULT) while driving, holds (the bit
        # clears at that valid command) and, since issue 20, stays held, latched, until a
        # person re-selects a mode; then the brake is released again
        seen: list[dict[str, Any]] = []

        def latched() -> bool:
            seen.append(console.state())
            return bool(seen[-1]["rearm_required"])

        try:
            _wait(latched, 10.0, "the fault latched", 0.1)
        except TimeoutError:
            s = seen[-1]
            raise TimeoutError(f"not latched: mode {s['mode']}, alarms {s['alarms']}") from None
        time.sleep(0.5)
        held = board.state
        assert held is not None and held.brake == 1, "the motor restarted by itself"
        again = {"mode": "length", "target_length_m": target}
        rearmed = board.state  # the MCU's clock just before the operator's re-arm
        code, answer = console.call("PUT", "/mode", again, operator=True)
        if code != 200:
            raise RuntimeError(f"PUT /mode length (the re-arm): {code} {answer}")
        st = board.wait_state(
            lambda s: s.brake_fall_us > rise_us and s.brake == 0, 10.0, "the host back in control"
        )
        assert resumed is not None and rearmed is not None
        # from the re-arm command to the brake released: the command's way through the console
        result["watchdog_recovery_ms"] = round((st.brake_fall_us - rearmed.t_us) / 1000.0, 1)
        console.call("POST", "/stop")
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        proc = None
        final = board.state
        assert final is not None
        result.update(
            rx_ring_peak_bytes=final.rx_peak,
            rx_ring_dropped_bytes=final.rx_drop,
            cmd_frames=final.cmd_frames,
            sim_lag_max_ms=round(board.max_lag_us / 1000.0, 1),
        )
    finally:
        if proc is not None:
            proc.kill()
            proc.wait(timeout=10)
        coupling.stop()
        board.close()
        emus.stop()
    result.update(
        in_band(truth, recorded_ticks(tmp / "data" / "recordings.sqlite3"), traj.duration_s)
    )
    size = elf.parent / "size.json"
    if size.is_file():
        result.update(json.loads(size.read_text()))
    result["elapsed_s"] = round(time.monotonic() - t_start, 1)
    tmp_ctx.cleanup()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="scripts/firmware.sh hil", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--trajectory", default="linear", help="ROV trajectory (default linear)")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    parser.add_argument("--seed", type=int, default=0, help="plant seed")
    parser.add_argument("--elf", type=Path, default=ELF)
    parser.add_argument("--harness", type=Path, default=HARNESS)
    parser.add_argument(
        "--keep", type=Path, default=None, help="keep logs (rig, serve, truth) here"
    )
    args = parser.parse_args(argv)
    from controller.trajectories import TRAJECTORIES

    if args.trajectory not in TRAJECTORIES:
        parser.error(
            f"--trajectory: unknown {args.trajectory!r} ({', '.join(sorted(TRAJECTORIES))})"
        )
    result = run(args.trajectory, args.elf, args.harness, args.seed, args.keep)
    if args.json:
        print(json.dumps(result), flush=True)
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    if not result["realtime_ok"]:
        print(
            "firmware hil: the emulated MCU fell behind the wall clock (sim_lag_trajectory_ms): "
            "the figures are the machine's load, not the firmware's",
            file=sys.stderr,
        )
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
