"""The telemetry frame: the JSON text of the newest state, encoded once per tick and shared by
every websocket client (app/api/ws.py)."""

from __future__ import annotations

import dataclasses
import json

from app.api.auth import AnnouncedEvent, ControlLease
from app.api.schemas import active_targets, state_dict
from app.runtime.api import RuntimeSnapshot


class FrameCache:
    """The JSON text of the newest frame, built once per (tick, lease state, acknowledgements)."""

    def __init__(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._text = ""
        self.encoded = 0

    def frame(
        self,
        snap: RuntimeSnapshot,
        lease: ControlLease,
        acked: dict[str, str],
        ack_version: int,
        feed: tuple[int, list[AnnouncedEvent]] = (0, []),
    ) -> str:
        """``feed``: (version, events) of the console's announcements; the frame also carries
        the operator's targets the core holds (from the snapshot's status)."""
        view = lease.view()
        key = (snap.seq, view.holder_tag, view.requested_by, ack_version, feed[0])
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
                    "events": feed[1],
                    "targets": active_targets(snap.status),
                },
                allow_nan=False,
                separators=(",", ":"),
            )
            self._key = key
            self.encoded += 1
        return self._text
