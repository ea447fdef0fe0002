"""End to end over the real links: the runtime ticking the core at 25 Hz real time over the
serial feeder driver (pty) and the ArduSub MAVLink driver (UDP on 127.0.0.1), against the
device emulators backed by the simulated plant.

1. The linear trajectory (Section 4.3) in gap mode, emulators in their own process (as a real
   board and vehicle would be): the true gap within +-0.15 m of the target >= 80 % of the ticks,
   the acceptance figure of the in-process plant (tests/runtime/test_sim_runtime.py).
2. The faults of issue 5 section 5, one after the other on one live rig, each with its asserted
   outcome and its measured reaction time (printed; TETHERCTL_E2E_REPORT=path writes JSON).
"""

from __future__ import annotations

import asyncio
import csv
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli.calibrate import calibration_toml
from app.runtime.api import RuntimeSnapshot
from app.runtime.clock import RealTimeClock
from app.runtime.factory import build_hardware_parts
from app.runtime.runtime import Runtime
from controller.commands import AlarmCode, Mode, ReferenceLength, Release, SetMode
from controller.sensing import plant_flex_calibration
from controller.signals import FeederCommand, FeederFault
from controller.trajectories import TRAJECTORIES
from hardware.config import HardwareConfig, parse_config
from hardware.emulators.world import Emulators, build_emulators, tank_scenario
from hardware.hw_rig import HardwareRig
from hardware.interfaces import LinkState
from tests.hardware.conftest import free_udp_port

pytestmark = pytest.mark.slow

LOOP_HZ = 25.0
IN_BAND_M = 0.15  # fixed by the issue
REQUIRED_FRACTION = 0.80  # fixed by the issue
PHASES = (("lead_in", 0, 5), ("forward", 5, 20), ("stop", 20, 25), ("backward", 25, 35),
          ("tail", 35, 41))  # fmt: skip


def rig_config(
    tmp: Path, link: str, udp_port: int, plant: dict[str, float], **controller: float
) -> HardwareConfig:
    """The rig file an operator would write for this plant, with the calibration file that
    `tetherctl calibrate flex` would have produced for its sensor."""
    cal = tmp / "flex-calibration.toml"
    cal.write_text(calibration_toml(plant_flex_calibration(), "the simulated plant"))
    return parse_config(
        {
            "feeder": {
                "port": link,
                "wheel_radius_m": plant["wheel_radius_m"],
                "ticks_per_rev": int(plant["ticks_per_rev"]),
                "max_line_speed_m_s": plant["max_line_speed_m_s"],
            },
            "vehicle": {"mavlink": f"udpin:127.0.0.1:{udp_port}"},
            "flex": {"source": "mavlink", "calibration": str(cal)},
            "controller": {"initial_length_m": plant["deployed_length_m"], **controller},
        }
    )


async def until(
    rt: Runtime, predicate: Callable[[RuntimeSnapshot], bool], timeout_s: float, what: str
) -> RuntimeSnapshot:
    deadline = time.monotonic() + timeout_s
    while True:
        snap = rt.latest()
        if predicate(snap):
            return snap
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.01)


def alarms(s: RuntimeSnapshot) -> set[AlarmCode]:
    return {a.code for a in s.status.alarms}


async def rearm(rt: Runtime, what: str, mode: Mode = Mode.GAP) -> RuntimeSnapshot:
    """Issue 20: a hardware fault while powered latches the feeder in hold; it runs again
    only when a person re-selects a mode. Wait for the latch, re-arm, wait for calm."""
    s = await until(rt, lambda s: s.status.rearm_required, 3.0, f"{what}: latched")
    assert s.status.mode == Mode.HOLD and s.status.failsafe
    await asyncio.sleep(0.3)
    assert rt.latest().status.mode == Mode.HOLD  # it did not resume by itself
    answer = await rt.submit(SetMode(mode, source="test"))
    assert answer.accepted, answer.reason
    return await until(rt, lambda s: not alarms(s) and not s.status.failsafe, 3.0, what)


def all_inputs(s: RuntimeSnapshot) -> bool:
    return s.vehicle is not None and s.feeder is not None and s.status.flex_counts is not None


# --------------------------------------------------------------------------------------------
# 1. linear trajectory, emulators in their own process
# --------------------------------------------------------------------------------------------


def test_linear_trajectory_gap_regulation_over_real_links(tmp_path: Path) -> None:
    link = str(tmp_path / "ttyFEEDER")
    udp = free_udp_port()
    truth = tmp_path / "truth.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "emulate", "rig", "--pty", "--link", link,
         "--mavlink", f"udpout:127.0.0.1:{udp}", "--trajectory", "linear",
         "--start-on-signal", "--truth-csv", str(truth), "--duration", "150"],
        stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        plant: dict[str, float] = {}
        for _ in range(10):
            line = proc.stdout.readline()
            if line.startswith("plant:"):
                plant = {k: float(v) for k, v in (kv.split("=") for kv in line.split()[1:])}
                break
        assert plant, "the emulator did not describe its plant"
        rig, core, _ = build_hardware_parts(rig_config(tmp_path, link, udp, plant))
        rows: list[tuple[float, float]] = []
        traj = TRAJECTORIES["linear"]

        async def main() -> RuntimeSnapshot:
            rt = Runtime(rig, core, LOOP_HZ, RealTimeClock())
            await rt.start()
            try:
                await until(rt, all_inputs, 20.0, "samples from both emulators")
                await asyncio.sleep(0.2)  # the board has seen commands: WATCHDOG bit clear
                answer = await rt.submit(SetMode(Mode.GAP, source="test"))
                assert answer.accepted, answer.reason
                proc.send_signal(signal.SIGUSR1)  # the ROV starts the trajectory
                rt.add_observer(
                    lambda s: rows.append(
                        (
                            s.t_s,
                            math.nan if s.status.target_gap_m is None else s.status.target_gap_m,
                        )
                    )
                )
                await asyncio.sleep(traj.duration_s + 0.5)
                return rt.latest()
            finally:
                await rt.stop()

        last = asyncio.run(main())
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)

    # the plant's true gap, logged by the emulator on the shared monotonic clock
    with truth.open() as f:
        log = [r for r in csv.DictReader(f) if r["schedule_t_s"] and r["true_gap_m"]]
    mono = np.array([float(r["monotonic_s"]) for r in log])
    sched = np.array([float(r["schedule_t_s"]) for r in log])
    true_gap = np.array([float(r["true_gap_m"]) for r in log])
    a = np.array(rows)
    a = a[(a[:, 0] >= mono[0]) & (a[:, 0] <= mono[-1])]
    t_traj = np.interp(a[:, 0], mono, sched)
    keep = t_traj <= traj.duration_s
    err = np.abs(np.interp(a[:, 0], mono, true_gap) - a[:, 1])[keep]
    t_traj = t_traj[keep]
    inside = np.where(np.isfinite(err), err <= IN_BAND_M, False)
    fraction = float(inside.mean())
    phases = {n: float(inside[(t_traj >= lo) & (t_traj < hi)].mean()) for n, lo, hi in PHASES}
    detail = ", ".join(f"{k} {v:.0%}" for k, v in phases.items())
    loop = last.loop
    print(
        f"\nreal links (pty + UDP, emulators in their own process), linear trajectory, gap "
        f"mode: |gap - target| <= {IN_BAND_M} m for {fraction:.1%} of {len(err)} ticks "
        f"({detail}); loop {loop.ticks} ticks, {loop.overruns} overruns, jitter p99 "
        f"{loop.period_jitter_p99_ms:.1f} ms; links {last.links}"
    )
    _report({"linear_in_band_fraction": fraction, "phases": phases, "ticks": len(err)})
    assert len(err) >= 0.95 * traj.duration_s * LOOP_HZ  # 25 Hz real time held
    assert last.links["feeder"].frames_bad == 0 and last.links["vehicle"].frames_bad == 0
    assert fraction >= REQUIRED_FRACTION, f"in band {fraction:.1%} ({detail})"


def _target(s: RuntimeSnapshot) -> float:
    return math.nan if s.status.target_gap_m is None else s.status.target_gap_m


def _report(entry: dict[str, Any]) -> None:
    path = os.environ.get("TETHERCTL_E2E_REPORT")
    if not path:
        return
    p = Path(path)
    data = json.loads(p.read_text()) if p.exists() else {}
    data.update(entry)
    p.write_text(json.dumps(data, indent=2))


# --------------------------------------------------------------------------------------------
# 2. the faults of issue 5 section 5 on one live rig (emulators in this process)
# --------------------------------------------------------------------------------------------


class Live:
    """One rig over real links with its emulators and a per-tick log."""

    def __init__(self, tmp: Path) -> None:
        scenario = tank_scenario()
        self.link = str(tmp / "ttyFEEDER")
        self.udp = free_udp_port()
        self.emus: Emulators = build_emulators(
            feeder=True,
            rov_url=f"udpout:127.0.0.1:{self.udp}",
            link=self.link,
            use_plant=True,
            scenario=scenario,
        )
        assert self.emus.world is not None, "hardware.sim is part of this build"
        plant = {
            "deployed_length_m": scenario.deployed_length_m,
            "wheel_radius_m": scenario.feeder.wheel_radius_m,
            "ticks_per_rev": scenario.feeder.ticks_per_rev,
            "max_line_speed_m_s": scenario.feeder.max_line_speed_m_s,
        }
        self.max_length_m = round(scenario.deployed_length_m + 1.0, 3)
        cfg = rig_config(tmp, self.link, self.udp, plant, max_length_m=self.max_length_m)
        rig, core, _ = build_hardware_parts(cfg)
        self.rig: HardwareRig = rig
        self.rt = Runtime(rig, core, LOOP_HZ, RealTimeClock())
        self.log: list[RuntimeSnapshot] = []
        self.rt.add_observer(self.log.append)
        self.reactions: dict[str, float] = {}

    @property
    def board(self) -> Any:
        return self.emus.board

    @property
    def true_length_m(self) -> float:
        """The deployed length as the plant knows it (a mark read on the tether)."""
        world = self.emus.world
        assert world is not None
        with world.lock:
            sc = world.plant.scenario
            return float(
                sc.deployed_length_m + world.plant.feeder.ticks * sc.feeder.metres_per_tick
            )

    @property
    def vehicle(self) -> Any:
        return self.emus.vehicle

    def since(self, t: float) -> list[RuntimeSnapshot]:
        return [s for s in self.log if s.t_s >= t]

    async def first_hold_at_board_after(self, t: float, timeout_s: float = 2.0) -> float:
        """When the first zero-duty command (held; braked once slow) reached the board."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for t_cmd, cmd in list(self.board.command_log):
                if t_cmd >= t and (cmd.pwm == 0.0 or cmd.brake):
                    return float(t_cmd)
            await asyncio.sleep(0.005)
        raise AssertionError("no zero-duty command reached the board")


def test_faults_over_real_links(tmp_path: Path) -> None:
    live = Live(tmp_path)
    live.emus.start()
    try:
        asyncio.run(_fault_sequence(live))
    finally:
        live.emus.stop()
    print("\nreaction times over real links (s):")
    for name, value in live.reactions.items():
        print(f"  {name:40s} {value:.3f}")
    _report({"reactions_s": live.reactions})


async def _fault_sequence(live: Live) -> None:
    rt = live.rt
    cfg = live.rt.config()
    st = cfg.staleness
    period = 1.0 / LOOP_HZ
    await rt.start()
    try:
        await until(rt, all_inputs, 20.0, "samples from both emulators")
        await asyncio.sleep(0.2)
        answer = await rt.submit(SetMode(Mode.GAP, source="test"))
        assert answer.accepted, answer.reason
        await until(rt, lambda s: not s.status.failsafe and not s.status.alarms, 5.0, "calm")

        # -- flex samples stop: feeder holds within one tick, alarm, recovers ----------------
        live.vehicle.flex_paused = True
        t_cut = time.monotonic()
        s = await until(rt, lambda s: AlarmCode.FLEX_STALE in alarms(s), 3.0, "FLEX_STALE")
        last_flex = live.rig.flex.read()
        assert last_flex is not None
        for snap in live.since(t_cut):  # the first stale tick already holds
            age = snap.status.ages.flex_s
            if age is not None and age > st.flex_max_age_s:
                assert snap.status.failsafe, f"flex {age:.3f} s old but feeder not held"
        assert s.status.failsafe and s.status.mode == Mode.GAP
        t_hold = await live.first_hold_at_board_after(t_cut)
        live.reactions["flex stop -> hold at the board"] = t_hold - last_flex.t_s
        live.reactions["flex stop -> hold, beyond flex_max_age_s"] = (
            t_hold - last_flex.t_s - st.flex_max_age_s
        )
        assert t_hold - last_flex.t_s - st.flex_max_age_s <= 3 * period + 0.2
        live.vehicle.flex_paused = False
        t_back = time.monotonic()
        s = await until(rt, lambda s: not s.status.failsafe and not alarms(s), 3.0, "flex recovery")
        live.reactions["flex back -> gap control resumed"] = s.t_s - t_back
        assert s.status.mode == Mode.GAP

        # -- MAVLink heartbeat lost for 3 s: fixed fallback target, alarm --------------------
        live.vehicle.heartbeat_paused = True
        t_cut = time.monotonic()
        s = await until(
            rt,
            lambda s: s.vehicle is not None and not s.vehicle.link_ok,
            5.0,
            "link_ok False",
        )
        assert live.vehicle.last_heartbeat_t is not None
        hb_age = s.t_s - live.vehicle.last_heartbeat_t
        live.reactions["last heartbeat -> link_ok False"] = hb_age
        assert hb_age >= live.rig.vehicle.heartbeat_timeout_s  # type: ignore[attr-defined]
        s = await until(rt, lambda s: AlarmCode.VEHICLE_STALE in alarms(s), 2.0, "VEHICLE_STALE")
        assert s.status.mode == Mode.GAP and not s.status.failsafe  # regulating, not held
        assert s.status.rov_speed_m_s is None  # the ROV speed is no longer trusted
        live.reactions["heartbeat stop -> fallback target + alarm"] = s.t_s - t_cut
        await asyncio.sleep(max(0.0, 3.0 - (time.monotonic() - t_cut)))
        # the (shaped, tau = target_tau_s) target heads for the fixed fallback gap
        fallback = cfg.gap.fallback_gap_m
        dist = [abs(x.status.target_gap_m - fallback) for x in live.since(s.t_s)
                if x.status.target_gap_m is not None]  # fmt: skip
        assert dist and all(b <= a + 1e-9 for a, b in itertools.pairwise(dist))
        if dist[0] > 0.02:
            assert dist[-1] < 0.8 * dist[0]
        assert all(AlarmCode.VEHICLE_STALE in alarms(x) for x in live.since(s.t_s))
        live.vehicle.heartbeat_paused = False
        s = await until(
            rt, lambda s: s.vehicle is not None and s.vehicle.link_ok and not alarms(s), 3.0,
            "heartbeat recovery",
        )  # fmt: skip

        # -- feeder board silent: command zero (hold), alarm -------------------------------
        live.board.silent = True
        t_cut = time.monotonic()
        s = await until(rt, lambda s: AlarmCode.FEEDER_STALE in alarms(s), 3.0, "FEEDER_STALE")
        last_fb = live.rig.feeder.read()
        assert last_fb is not None and s.status.failsafe
        for snap in live.since(t_cut):
            age = snap.status.ages.feeder_s
            if age is not None and age > st.feeder_max_age_s:
                assert snap.status.failsafe
        t_hold = await live.first_hold_at_board_after(t_cut)
        live.reactions["board silent -> hold at the board"] = t_hold - last_fb.t_s
        live.board.silent = False
        await rearm(rt, "board back")  # issue 20: lost while powered, latched until re-armed

        # -- host -> board silent: the board's own watchdog stops the motor ------------------
        trips = len(live.board.watchdog_trips)
        live.board.deaf = True
        s = await until(rt, lambda s: len(live.board.watchdog_trips) > trips, 3.0, "watchdog")
        trip = live.board.watchdog_trips[-1]
        live.reactions["commands stop -> board watchdog stop"] = trip.t_s - trip.last_command_t_s
        assert trip.t_s - trip.last_command_t_s >= live.board.watchdog_ms / 1000.0
        assert live.board.applied == FeederCommand.hold()
        s = await until(rt, lambda s: AlarmCode.FEEDER_FAULT in alarms(s), 3.0, "FEEDER_FAULT")
        assert s.feeder is not None and FeederFault.WATCHDOG in s.feeder.faults
        assert s.status.failsafe
        live.board.deaf = False
        await rearm(rt, "watchdog clear")

        # -- the port disappears and reappears -------------------------------------------------
        live.emus.pty.vanish()  # type: ignore[union-attr]
        t_cut = time.monotonic()
        await until(
            rt, lambda s: s.links["feeder"].state == LinkState.LOST, 3.0, "feeder link LOST"
        )
        s = await until(rt, lambda s: AlarmCode.FEEDER_STALE in alarms(s), 3.0, "stale")
        assert s.status.failsafe and s.status.pwm_command == 0.0
        await asyncio.sleep(0.5)
        live.emus.pty.reappear()  # type: ignore[union-attr]
        t_back = time.monotonic()
        await until(
            rt,
            lambda s: s.links["feeder"].state == LinkState.OPEN and s.status.ages.feeder_s
            is not None and s.status.ages.feeder_s < st.feeder_max_age_s,
            5.0,
            "feeder reconnected",
        )  # fmt: skip
        s = await rearm(rt, "feeder reconnected")
        live.reactions["port back -> control resumed (re-armed)"] = s.t_s - t_back
        assert s.links["feeder"].reconnects == 1
        del t_cut

        # -- garbage and corrupted frames at 10 % of the traffic -------------------------------
        bad0 = rt.latest().links["feeder"].frames_bad
        t0 = time.monotonic()
        live.board.garbage_fraction = 0.10
        await asyncio.sleep(3.0)
        live.board.garbage_fraction = 0.0
        window = [x for x in live.since(t0) if x.t_s <= t0 + 3.0]
        assert window and not any(x.status.failsafe for x in window)  # control unaffected
        assert all(AlarmCode.FEEDER_STALE not in alarms(x) for x in window)
        bad = rt.latest().links["feeder"].frames_bad - bad0
        assert bad >= 1
        live.reactions["garbage 10 %: bad frames counted in 3 s"] = float(bad)

        # -- encoder stall: PWM applied but no ticks -> motor off, fault ---------------------
        length = rt.latest().status.length_m
        answer = await rt.submit(
            SetMode(Mode.LENGTH, target_length_m=min(length + 0.9, live.max_length_m))
        )
        assert answer.accepted, answer.reason
        await until(rt, lambda s: abs(s.status.pwm_command) >= 0.3, 3.0, "driving")
        live.board.encoder_stalled = True
        t_cut = time.monotonic()
        s = await until(rt, lambda s: AlarmCode.ENCODER_STALL in alarms(s), 3.0, "stall")
        assert s.status.pwm_command == 0.0  # the tick that raises the fault stops the motor
        t_off = await live.first_hold_at_board_after(t_cut)
        live.reactions["encoder stall -> motor off at the board"] = t_off - t_cut
        live.board.encoder_stalled = False
        # issue 20: the frozen count catches up with the wheel at once, further than it can
        # turn in a period: implausible, latched, and the length (which missed the wheel's
        # travel while the count was frozen) doubted; before, it was re-based in silence
        s = await until(rt, lambda s: not s.status.length_certain, 3.0, "the length doubted")
        assert "jumped by" in next(
            a.message for a in s.status.alarms if a.code == AlarmCode.LENGTH_UNCERTAIN
        )
        answer = await rt.submit(SetMode(Mode.HOLD, source="test"))  # acknowledges the stall
        assert answer.accepted, answer.reason
        await until(rt, lambda s: AlarmCode.ENCODER_STALL not in alarms(s), 3.0, "stall clear")
        answer = await rt.submit(ReferenceLength(round(live.true_length_m, 3), source="test"))
        assert answer.accepted, answer.reason  # read at a mark on the tether
        await until(rt, lambda s: s.status.length_certain and not alarms(s), 3.0, "proven")

        # -- length limit: payout stops exactly there --------------------------------------
        refused = await rt.submit(Release(length_m=3.0, speed_m_s=0.3, source="test"))
        assert not refused.accepted and "above the maximum" in refused.reason
        answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=live.max_length_m))
        assert answer.accepted, answer.reason
        s = await until(rt, lambda s: AlarmCode.LENGTH_MAX in alarms(s), 15.0, "LENGTH_MAX")
        await asyncio.sleep(1.0)
        s = rt.latest()
        assert abs(s.status.line_speed_m_s) < 0.02  # stopped
        assert s.status.length_m == pytest.approx(live.max_length_m, abs=0.02)
        live.reactions["length limit: overshoot (m)"] = s.status.length_m - live.max_length_m
    finally:
        await rt.stop()
    assert live.board.applied == FeederCommand.hold()  # stop leaves the feeder held
    assert rt.tick_errors == 0


# --------------------------------------------------------------------------------------------
# 3. a board whose configuration ack differs from the request: the core never runs it
# --------------------------------------------------------------------------------------------


def test_config_ack_mismatch_holds_the_core_over_real_links(tmp_path: Path) -> None:
    live = Live(tmp_path)
    live.board.config_ack_override = {"watchdog_ms": 2000}  # a board that will not do 250 ms
    live.emus.start()
    try:
        asyncio.run(_config_mismatch(live))
    finally:
        live.emus.stop()


async def _config_mismatch(live: Live) -> None:
    rt = live.rt
    await rt.start()
    try:
        s = await until(
            rt, lambda s: s.links["feeder"].state == LinkState.FAULT, 20.0, "feeder link FAULT"
        )
        detail = s.links["feeder"].detail
        assert "watchdog_ms sent 250, board answered 2000" in detail
        await until(rt, lambda s: s.vehicle is not None, 10.0, "vehicle telemetry")
        sent0 = live.board.frames_sent
        await until(rt, lambda s: live.board.frames_sent >= sent0 + 10, 3.0, "board reporting")
        assert rt.latest().feeder is None  # nothing from this board reaches the core
        answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=live.max_length_m))
        assert not answer.accepted and "feeder feedback" in answer.reason
        s = rt.latest()
        assert AlarmCode.FEEDER_STALE in alarms(s) and s.status.pwm_command == 0.0
        assert all(cmd == FeederCommand.hold() for _, cmd in list(live.board.command_log))
    finally:
        await rt.stop()
