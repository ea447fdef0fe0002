"""Named operators and viewers that persist (issue 11): ``data_dir/users.json``.

Each person has a role and a secret (a bearer token ``tcu_<id>_<random>``, 256 random bits)
that is shown once, when it is made (``tetherctl users add|rotate``). The file keeps only a
SHA-256 of the random part (high-entropy secrets need no slow hash), is written atomically
with mode 0600, and is re-read when it changes, so a user added, removed or rotated on the
host takes effect at the next request without a restart, and logins survive restarts.
The console checks these secrets in :class:`app.api.auth.TokenAuthority` next to the two
shared tokens; the audit log then names the person.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

from app.api.auth import Credential, Role

USERS_FILE = "users.json"
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._@-]{0,39}$")
PREFIX = "tcu_"
_TOKEN = re.compile(r"^tcu_([0-9a-f]{12})_([A-Za-z0-9_-]{43})$")


class UserError(ValueError):
    """A bad user name, role, or an unknown / duplicate user; one line."""


@dataclass(frozen=True, slots=True)
class User:
    name: str
    role: Role
    key_id: str
    secret_sha256: str
    created: float

    def credential(self) -> Credential:
        return Credential(f"user:{self.name}:{self.key_id}", self.role, person=self.name)


def _digest(random_part: str) -> str:
    return hashlib.sha256(random_part.encode()).hexdigest()


class UserStore:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._stamp: tuple[int, int] | None = None
        self._users: dict[str, User] = {}

    # --- reading (every request: one stat, a reload only when the file changed)

    def _load(self) -> dict[str, User]:
        try:
            st = self.path.stat()
        except FileNotFoundError:
            self._stamp, self._users = None, {}
            return self._users
        stamp = (st.st_mtime_ns, st.st_size)
        if stamp != self._stamp:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            users = {}
            for u in data.get("users", []):
                user = User(
                    u["name"], Role(u["role"]), u["key_id"], u["secret_sha256"], u["created"]
                )
                users[user.name] = user
            self._users, self._stamp = users, stamp
        return self._users

    def users(self) -> list[User]:
        with self._lock:
            return sorted(self._load().values(), key=lambda u: u.name)

    def identify(self, token: str) -> Credential | None:
        m = _TOKEN.match(token)
        if m is None:
            return None
        key_id, random_part = m.groups()
        with self._lock:
            try:
                users = self._load()
            except (OSError, ValueError, KeyError, TypeError):
                return None  # an unreadable file admits nobody
        given = _digest(random_part)
        found = None
        for user in users.values():
            if hmac.compare_digest(user.key_id, key_id) & hmac.compare_digest(
                user.secret_sha256, given
            ):
                found = user
        return found.credential() if found is not None else None

    # --- changing (the CLI on the host)

    def _save(self, users: dict[str, User]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "version": 1,
            "users": [
                {
                    "name": u.name,
                    "role": u.role.value,
                    "key_id": u.key_id,
                    "secret_sha256": u.secret_sha256,
                    "created": u.created,
                }
                for u in sorted(users.values(), key=lambda u: u.name)
            ],
        }
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(payload, f, indent=1)
        os.chmod(tmp, 0o600)
        os.replace(tmp, self.path)

    def _new_secret(self, name: str, role: Role, created: float) -> tuple[User, str]:
        key_id = secrets.token_hex(6)
        random_part = secrets.token_urlsafe(32)
        token = f"{PREFIX}{key_id}_{random_part}"
        assert _TOKEN.match(token), "token format"
        return User(name, role, key_id, _digest(random_part), created), token

    def add(self, name: str, role: str) -> str:
        """Add a person; returns the secret (shown once, never stored)."""
        if not NAME.match(name):
            raise UserError(
                f"user name {name!r}: 1-40 letters, digits or ._@- (first a letter or digit)"
            )
        try:
            r = Role(role)
        except ValueError:
            raise UserError(f"role {role!r}: must be operator or viewer") from None
        with self._lock:
            users = dict(self._load())
            if name in users:
                raise UserError(f"user {name!r} exists (rotate gives a new secret)")
            user, token = self._new_secret(name, r, time.time())
            users[name] = user
            self._save(users)
        return token

    def rotate(self, name: str) -> str:
        """A new secret for ``name``; the old one stops working at once."""
        with self._lock:
            users = dict(self._load())
            if name not in users:
                raise UserError(f"no user {name!r}")
            old = users[name]
            users[name], token = self._new_secret(name, old.role, old.created)
            self._save(users)
        return token

    def remove(self, name: str) -> None:
        with self._lock:
            users = dict(self._load())
            if name not in users:
                raise UserError(f"no user {name!r}")
            del users[name]
            self._save(users)


class UserListed(TypedDict):
    """A named user as ``tetherctl users list`` shows it (never the secret)."""

    name: str
    role: str
    created: float  # Unix time


def listing(store: UserStore) -> list[UserListed]:
    return [{"name": u.name, "role": u.role.value, "created": u.created} for u in store.users()]
