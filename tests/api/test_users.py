"""Named operators and viewers that persist (issue 11): `tetherctl users`, hashed secrets in
the data directory (0600), logins that survive restarts, the audit names the person, and the
console's checks unchanged (sessions bound to the credential, the lease to its session)."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.users import USERS_FILE, UserError, UserStore
from tests.api.helpers import OP, auth, make_settings

ROOT = Path(__file__).resolve().parents[2]


def test_store_keeps_only_hashes_in_a_0600_file(tmp_path: Path) -> None:
    store = UserStore(tmp_path / USERS_FILE)
    alice = store.add("alice", "operator")
    victor = store.add("victor", "viewer")
    path = tmp_path / USERS_FILE
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    text = path.read_text()
    assert alice not in text and alice.split("_")[-1] not in text and victor not in text
    a = store.identify(alice)
    assert a is not None and a.role == "operator" and a.person == "alice"
    v = store.identify(victor)
    assert v is not None and v.role == "viewer" and v.person == "victor"
    assert store.identify(alice[:-1] + ("A" if alice[-1] != "A" else "B")) is None
    assert store.identify("tcu_000000000000_" + "x" * 43) is None
    new = store.rotate("alice")
    assert store.identify(alice) is None and store.identify(new) is not None
    store.remove("alice")
    assert store.identify(new) is None
    for bad in (lambda: store.add("victor", "viewer"), lambda: store.add("x y", "viewer")):
        with pytest.raises(UserError):
            bad()
    with pytest.raises(UserError, match="role"):
        store.add("bob", "admin")
    with pytest.raises(UserError, match="no user"):
        store.remove("nobody")


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli.main", "users", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "TETHER_PORT": "9130"},
    )


def _token(out: str) -> str:
    import re

    found = re.search(r"tcu_[0-9a-f]{12}_[A-Za-z0-9_-]{43}", out)
    assert found, out
    return found.group(0)


def test_cli_add_list_rotate_remove(tmp_path: Path) -> None:
    r = cli("add", "alice", "--role", "operator", "--data-dir", str(tmp_path))
    assert r.returncode == 0, r.stderr
    token = _token(r.stdout)
    assert f"http://HOST:9130/?token={token}" in r.stdout
    r = cli("list", "--json", "--data-dir", str(tmp_path))
    assert json.loads(r.stdout)[0] | {"created": 0} == {
        "name": "alice",
        "role": "operator",
        "created": 0,
    }
    assert token not in r.stdout
    r = cli("rotate", "alice", "--data-dir", str(tmp_path))
    assert r.returncode == 0 and _token(r.stdout) != token
    r = cli("add", "alice", "--data-dir", str(tmp_path))
    assert r.returncode == 2 and "exists" in r.stderr and len(r.stderr.splitlines()) == 1
    assert cli("remove", "alice", "--data-dir", str(tmp_path)).returncode == 0
    assert cli("list", "--json", "--data-dir", str(tmp_path)).stdout.strip() == "[]"


def app_for(data: Path) -> Any:
    return create_app(make_settings(data, record=False))


def test_named_users_log_in_across_restarts_and_the_audit_names_them(tmp_path: Path) -> None:
    data = tmp_path / "data"
    store = UserStore(data / USERS_FILE)
    alice = store.add("alice", "operator")
    victor = store.add("victor", "viewer")
    as_alice = auth(alice, "alice-tab", "mallory")  # a declared name does not override
    with TestClient(app_for(data)) as c:
        who = c.get("/api/v1/whoami", headers=as_alice).json()
        assert who["role"] == "operator" and who["name"] == "alice"
        r = c.put("/api/v1/mode", json={"mode": "hold"}, headers=as_alice)
        assert r.status_code == 200, r.text
        # the viewer user reads, never commands
        assert c.get("/api/v1/state", headers=auth(victor, "v-tab")).status_code == 200
        assert c.put("/api/v1/mode", json={"mode": "hold"}, headers=auth(victor)).status_code == 403
        # the session stays bound to alice's credential: the shared token cannot use it
        assert (
            c.get("/api/v1/whoami", headers=auth(OP["Authorization"][7:], "alice-tab")).status_code
            == 403
        )
        # the lease is alice's session's: another operator session is refused
        r = c.put("/api/v1/mode", json={"mode": "hold"}, headers=OP)
        assert r.status_code == 409, r.text
        audit = c.get("/api/v1/audit", headers=as_alice).json()
    mine = [e for e in audit if e["action"].startswith("mode")]
    assert mine and mine[0]["name"] == "alice"
    # a restart (a new app over the same data directory): the same secret still works
    with TestClient(app_for(data)) as c:
        assert c.get("/api/v1/whoami", headers=auth(alice, "t2")).json()["name"] == "alice"
        new = store.rotate("alice")  # on the host, while the console runs
        assert c.get("/api/v1/whoami", headers=auth(alice, "t3")).status_code == 401
        assert c.get("/api/v1/whoami", headers=auth(new, "t4")).status_code == 200


@pytest.mark.slow
def test_first_start_of_serve_makes_one_operator_login_shown_once(tmp_path: Path) -> None:
    import signal
    import time

    import httpx

    from tests.api.live_server import free_port

    outputs = []
    for _ in range(2):
        port = free_port()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "app.cli.main",
                "serve",
                "--sim",
                "--no-viewer",
                "--port",
                str(port),
                "--data-dir",
                str(tmp_path),
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        try:
            deadline = time.monotonic() + 60
            while True:
                assert proc.poll() is None, proc.communicate()
                try:
                    if httpx.get(f"http://127.0.0.1:{port}/api/v1/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                assert time.monotonic() < deadline
                time.sleep(0.1)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=30)
        outputs.append(out)
    first, second = outputs
    assert "first start: made the operator login 'operator'" in first
    token = _token(first.split("first start:")[1])
    assert UserStore(tmp_path / USERS_FILE).identify(token) is not None
    assert "first start" not in second and token not in second
