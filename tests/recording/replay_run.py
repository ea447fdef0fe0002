"""Record a short run with the REAL lock-step simulated runtime (app.runtime.factory) through
`RecordedRuntime`, for the replay tests: 10 s at 25 Hz, the ROV driven so the gap changes."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from app.recording.recorder import recorder_for
from app.recording.schema import TICK_NAMES
from app.recording.store import RunStore
from app.recording.wiring import RecordedRuntime
from app.runtime.factory import build_sim_runtime
from controller.signals import RovSetpoint

LOOP_HZ = 25.0
TICKS = 251  # t_s = 0 .. 10 s


def record_run(data_dir: Path) -> tuple[int, dict[int, dict[str, Any]]]:
    """Record one run into ``data_dir``; returns its id and its rows by seq (from the store)."""

    async def go() -> int:
        runtime = build_sim_runtime(lockstep=True, loop_hz=LOOP_HZ, seed=3)
        recorded = RecordedRuntime(runtime, recorder_for(runtime, data_dir, label="replay-test"))
        await runtime.run_ticks(1)
        await recorded.sim.drive_rov(RovSetpoint(surge_speed_m_s=0.3, depth_m=1.0, yaw_rad=0.0))
        await runtime.run_ticks(TICKS - 1)
        run_id = recorded.recorder.run_id
        await recorded.stop()  # commits and stamps the run's end
        assert run_id is not None
        return run_id

    run_id = asyncio.run(go())
    cols = RunStore(data_dir).ticks(run_id)
    rows = {
        int(seq): {name: cols[name][i] for name in TICK_NAMES} for i, seq in enumerate(cols["seq"])
    }
    assert len(rows) == TICKS, len(rows)
    return run_id, rows
