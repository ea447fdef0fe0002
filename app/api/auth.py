"""Who may do what at the console: bearer tokens and roles, the control lease, the audit log.

Two roles: ``operator`` (may command) and ``viewer`` (read only). A session id (chosen by the
client, random in the dashboard) is bound to the credential that first presented it, so nobody
else can act in it. Among operator sessions exactly one holds the control lease at a time;
only that session's own requests and telemetry websocket keep it alive, and it is released
(feeder to hold) when they stay silent too long. Nobody else learns the holder's session id:
lease views carry an opaque tag of it. Every command is appended to a JSONL audit log (who,
what, when, accepted or refused).
"""

from __future__ import annotations

import asyncio
import enum
import hashlib
import hmac
import json
import os
import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypedDict

from app.jsonable import to_jsonable


class Role(enum.StrEnum):
    OPERATOR = "operator"
    VIEWER = "viewer"


_TAG_SALT = secrets.token_bytes(16)  # per process: tags cannot be precomputed


def session_tag(session: str) -> str:
    """An opaque, stable tag of a session id: shows who holds the lease without telling the
    id itself (which would let anybody present it as theirs)."""
    return hashlib.sha256(_TAG_SALT + session.encode()).hexdigest()[:16]


@dataclass(frozen=True, slots=True)
class Principal:
    """An authenticated caller: its role, the credential it presented, its session and a
    display name."""

    role: Role
    session: str
    name: str
    client: str = ""
    credential: str = ""  # which credential (token) authenticated it; sessions bind to it

    @property
    def who(self) -> str:
        return f"{self.name} ({self.role.value}, session {self.session_tag[:8]})"

    @property
    def session_tag(self) -> str:
        return session_tag(self.session)


@dataclass(frozen=True, slots=True)
class Credential:
    """A bearer token's identity: its role and a stable id (sessions are bound to the id)."""

    id: str
    role: Role
    person: str | None = None  # a named user (app.api.users): the audit names them


class UserDirectory(Protocol):
    """Named, persistent secrets (``app.api.users.UserStore``)."""

    def identify(self, token: str) -> Credential | None: ...


class TokenAuthority:
    """Maps bearer tokens to credentials (constant-time comparison of every known token)."""

    def __init__(
        self, operator_token: str, viewer_token: str, users: UserDirectory | None = None
    ) -> None:
        if operator_token == viewer_token:
            raise ValueError("operator and viewer tokens must differ")
        self._tokens = (
            (operator_token.encode(), Credential("operator", Role.OPERATOR)),
            (viewer_token.encode(), Credential("viewer", Role.VIEWER)),
        )
        self._users = users  # app.api.users.UserStore: named, persistent secrets (optional)

    def identify(self, token: str | None) -> Credential | None:
        if not token:
            return None
        given = token.encode()
        found: Credential | None = None
        for known, credential in self._tokens:
            if hmac.compare_digest(known, given):
                found = credential
        if found is None and self._users is not None:
            found = self._users.identify(token)
        return found

    def role_of(self, token: str | None) -> Role | None:
        credential = self.identify(token)
        return credential.role if credential is not None else None


class SessionTaken(Exception):  # noqa: N818 - the name is the contract
    """A session id presented with another credential than the one it is bound to (403)."""


class SessionBook:
    """Session ids bound to the credential that first presented them (thread-safe, bounded:
    the least recently used bindings are forgotten first)."""

    def __init__(self, capacity: int = 10_000) -> None:
        self._capacity = capacity
        self._bound: OrderedDict[str, str] = OrderedDict()
        self._lock = threading.Lock()

    def bind(self, session: str, credential: str) -> None:
        """Bind ``session`` to ``credential``, or raise SessionTaken when another holds it."""
        with self._lock:
            owner = self._bound.get(session)
            if owner is not None and owner != credential:
                raise SessionTaken("this session belongs to another credential: use your own")
            self._bound[session] = credential
            self._bound.move_to_end(session)
            while len(self._bound) > self._capacity:
                self._bound.popitem(last=False)


class LeaseError(Exception):
    """The control lease is held by another session (HTTP 409)."""

    def __init__(self, message: str, holder: LeaseInfo | None) -> None:
        super().__init__(message)
        self.holder = holder


@dataclass(frozen=True, slots=True)
class LeaseInfo:
    session: str
    name: str
    since_wall_s: float
    last_seen_s: float  # monotonic


@dataclass(frozen=True, slots=True)
class LeaseView:
    """What everybody may see about the lease (the API's lease schema). The holder's session
    appears only as a tag: compare it with your own ``session_tag``."""

    holder_tag: str | None
    holder_name: str | None
    since_wall_s: float | None
    silent_s: float | None  # how long the holder has been silent, s
    requested_by: str | None
    timeout_s: float
    you_hold_it: bool = False


class ControlLease:
    """At most one operator session may command; thread-safe, clock injectable for tests."""

    def __init__(self, timeout_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout_s = timeout_s
        self._clock = clock
        self._lock = threading.Lock()
        self._holder: LeaseInfo | None = None
        self._requested_by: str | None = None

    def view(self, who: Principal | None = None) -> LeaseView:
        """The lease as ``who`` (None: anybody) may see it."""
        with self._lock:
            h = self._holder
            return LeaseView(
                holder_tag=session_tag(h.session) if h else None,
                holder_name=h.name if h else None,
                since_wall_s=h.since_wall_s if h else None,
                silent_s=(self._clock() - h.last_seen_s) if h else None,
                requested_by=self._requested_by,
                timeout_s=self.timeout_s,
                you_hold_it=h is not None and who is not None and h.session == who.session,
            )

    def holder(self) -> LeaseInfo | None:
        with self._lock:
            return self._holder

    def acquire(self, who: Principal, force: bool = False) -> LeaseInfo:
        """Take the lease if it is free or ours (or forced); else LeaseError."""
        if who.role is not Role.OPERATOR:
            raise LeaseError("only an operator can hold the control lease", self.holder())
        with self._lock:
            h = self._holder
            if h is not None and h.session != who.session and not force:
                raise LeaseError(f"control lease held by {h.name}", h)
            now = self._clock()
            since = h.since_wall_s if h is not None and h.session == who.session else time.time()
            self._holder = LeaseInfo(who.session, who.name, since, now)
            if self._requested_by is not None and (force or h is None or h.session != who.session):
                self._requested_by = None
            return self._holder

    def ensure(self, who: Principal) -> LeaseInfo:
        """Before a command: take a free lease, keep ours, refuse when another holds it."""
        return self.acquire(who, force=False)

    def request(self, who: Principal) -> LeaseView:
        """Ask the holder to hand over (shown to the holder)."""
        with self._lock:
            if self._holder is not None and self._holder.session != who.session:
                self._requested_by = who.name
        return self.view(who)

    def release(self, who: Principal) -> bool:
        with self._lock:
            if self._holder is not None and self._holder.session == who.session:
                self._holder = None
                self._requested_by = None
                return True
            return False

    def touch(self, who: Principal) -> None:
        """The holder's own request or websocket showed it is alive (nobody else's can)."""
        if who.role is not Role.OPERATOR:
            return
        with self._lock:
            h = self._holder
            if h is not None and h.session == who.session:
                self._holder = LeaseInfo(h.session, h.name, h.since_wall_s, self._clock())

    def expire(self) -> LeaseInfo | None:
        """Release a lease silent longer than the timeout; returns the expired holder."""
        with self._lock:
            h = self._holder
            if h is not None and self._clock() - h.last_seen_s > self.timeout_s:
                self._holder = None
                self._requested_by = None
                return h
            return None


RECENT_EVENTS = 12  # accepted entries kept for the consoles' announcements


class AuditEntry(TypedDict):
    """One line of the audit log (``AuditEntryOut`` on the wire); ``body`` is JSON-able."""

    wall_time_s: float
    time: str  # UTC, ISO 8601
    role: str | None
    session: str | None
    name: str | None
    client: str | None
    action: str
    body: object
    accepted: bool
    status: int
    reason: str


class AnnouncedEvent(TypedDict):
    """An accepted command as every console announces it (the session as its tag only)."""

    id: int
    wall_time_s: float
    name: str | None
    tag: str | None
    action: str
    reason: str
    body: object


class AuditLog:
    """Append-only JSONL file: one line per command (who, what, when, accepted/refused).

    The newest accepted entries are also kept in memory (:meth:`recent`, without session ids:
    a session appears as its tag) so every console can announce what somebody else changed."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._recent: list[AnnouncedEvent] = []
        self.version = 0  # counts accepted entries

    def record(
        self,
        who: Principal | None,
        action: str,
        body: object,
        accepted: bool,
        status: int,
        reason: str = "",
    ) -> AuditEntry:
        now = time.time()
        entry: AuditEntry = {
            "wall_time_s": now,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(now))
            + f".{int(now % 1 * 1000):03d}Z",
            "role": who.role.value if who else None,
            "session": who.session if who else None,
            "name": who.name if who else None,
            "client": who.client if who else None,
            "action": action,
            "body": body,
            "accepted": accepted,
            "status": status,
            "reason": reason,
        }
        line = json.dumps(to_jsonable(entry), allow_nan=False, sort_keys=True)
        with self._lock, self.path.open("a", encoding="utf-8") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
            if accepted:
                self.version += 1
                shown: AnnouncedEvent = {
                    "id": self.version,
                    "wall_time_s": now,
                    "name": entry["name"],
                    "tag": session_tag(who.session) if who else None,
                    "action": action,
                    "reason": reason,
                    "body": to_jsonable(body),
                }
                self._recent = [*self._recent[-(RECENT_EVENTS - 1) :], shown]
        return entry

    def recent(self) -> list[AnnouncedEvent]:
        """The newest accepted entries, oldest first: id, wall_time_s, name, tag (of the
        session), action, reason, body."""
        with self._lock:
            return list(self._recent)

    async def arecord(
        self,
        who: Principal | None,
        action: str,
        body: object,
        accepted: bool,
        status: int,
        reason: str = "",
    ) -> AuditEntry:
        """:meth:`record` from async code: the write and its fsync run in a worker thread, so
        a slow disk never stalls the event loop that serves every console."""
        return await asyncio.to_thread(self.record, who, action, body, accepted, status, reason)

    def tail(self, n: int) -> list[AuditEntry]:
        """The newest ``n`` lines of the log, as written."""
        if not self.path.exists():
            return []
        with self._lock:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        return [json.loads(x) for x in lines[-n:]] if n > 0 else []
