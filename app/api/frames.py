"""The telemetry frame: the JSON text of the newest state, encoded once per tick and shared by
every websocket client (app/api/ws.py)."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from app.api.auth import ControlLease
from app.api.schemas import state_dict
from app.runtime.api import RuntimeSnapshot


class FrameCache:
    """The JSON text of the newest frame, built once per (tick, lease state, acknowledgements)."""

    def __init__(self) -> None:
        self._key: tuple[Any, ...] | None = None
        self._text = ""
        self.encoded = 0

    def frame(
        self,
        snap: RuntimeSnapshot,
        lease: ControlLease,
        acked: dict[str, str],
        ack_version: int,
    ) -> str:
        view = lease.view()
        key = (snap.seq, view.holder_tag, view.requested_by, ack_version)
        if key != self._key:
            shown = dataclasses.asdict(view)
            shown.pop("silent_s", None)  # changes every call: not part of a shared frame
            shown.pop("you_hold_it", None)  # per client: compare holder_tag with session_tag
            self._text = json.dumps(
                {
                    "type": "frame",
                    "seq": snap.seq,
                    "ts": snap.wall_time_s,
                    "state": state_dict(snap, acked),
                    "lease": shown,
                },
                allow_nan=False,
                separators=(",", ":"),
            )
            self._key = key
            self.encoded += 1
        return self._text
