"""Static checks of the Dockerfile (no Docker engine runs on these machines)."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def instructions() -> list[tuple[str, str]]:
    """The Dockerfile as (INSTRUCTION, arguments), continuation lines joined."""
    text = (ROOT / "Dockerfile").read_text(encoding="utf-8")
    joined = re.sub(r"\\\n", "", text)
    result = []
    for line in joined.splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        keyword, _, rest = stripped.partition(" ")
        result.append((keyword.upper(), rest.strip()))
    return result


def labels() -> dict[str, str]:
    found: dict[str, str] = {}
    for keyword, rest in instructions():
        if keyword == "LABEL":
            for token in shlex.split(rest):
                key, _, value = token.partition("=")
                found[key] = value
    return found


def test_base_image_is_slim_python_311() -> None:
    froms = [rest for keyword, rest in instructions() if keyword == "FROM"]
    assert froms == ["python:3.11-slim"]


def test_runs_as_non_root_user_with_data_volume() -> None:
    ins = instructions()
    users = [rest for keyword, rest in ins if keyword == "USER"]
    assert users and users[-1] not in ("root", "0")
    assert any(keyword == "VOLUME" and "/data" in rest for keyword, rest in ins)


def test_environment_binds_all_interfaces_explicitly() -> None:
    env = " ".join(rest for keyword, rest in instructions() if keyword == "ENV")
    assert "TETHER_HOST=0.0.0.0" in env
    for name in ("TETHER_DATA_DIR=/data", "TETHER_FEEDER_PORT=", "TETHER_MAVLINK_URL="):
        assert name in env


def test_exposes_console_and_viewer_ports_and_health_check() -> None:
    ins = instructions()
    exposed = {p for keyword, rest in ins if keyword == "EXPOSE" for p in rest.split()}
    assert {"8000", "8080"} <= exposed
    checks = [rest for keyword, rest in ins if keyword == "HEALTHCHECK"]
    assert checks and "/api/v1/health" in checks[0]


def test_single_worker_entry_point() -> None:
    cmds = [rest for keyword, rest in instructions() if keyword == "CMD"]
    assert json.loads(cmds[-1])[0] == "tetherctl"
    assert "--workers" not in cmds[-1]


def test_blueos_labels_parse_and_grant_ports_and_devices() -> None:
    found = labels()
    for key in ("version", "type", "tags", "company", "authors", "permissions", "requirements"):
        assert key in found, key
    for key in ("tags", "company", "authors", "permissions"):
        json.loads(found[key])
    permissions = json.loads(found["permissions"])
    assert {"8000/tcp", "8080/tcp"} <= set(permissions["ExposedPorts"])
    devices = permissions["HostConfig"]["Devices"]
    assert any(d["PathOnHost"].startswith("/dev/") for d in devices)
    assert any(b.endswith(":/data") for b in permissions["HostConfig"]["Binds"])


def test_rig_config_shipped_in_the_image_is_valid() -> None:
    from hardware.config import load_config

    env = " ".join(rest for keyword, rest in instructions() if keyword == "ENV")
    copies = [rest.split() for keyword, rest in instructions() if keyword == "COPY"]
    assert ["docker", "./docker"] in copies
    assert "TETHER_RIG_CONFIG=/opt/tetherctl/docker/rig.toml" in env
    cfg = load_config(ROOT / "docker" / "rig.toml", environ={})
    assert cfg.feeder.port == "/dev/ttyUSB0"


def test_installs_the_wheel_after_a_dependency_layer() -> None:
    """Not editable (the wheel carries the dashboard); the dependencies are installed from
    pyproject.toml alone, before the code is copied, so a code change reuses that layer."""
    ins = instructions()
    runs = [(i, rest) for i, (keyword, rest) in enumerate(ins) if keyword == "RUN"]
    assert not any(re.search(r"pip install[^&]*\s-e\s", rest) for _, rest in runs)
    copies = {rest.split()[0]: i for i, (keyword, rest) in enumerate(ins) if keyword == "COPY"}
    deps = [i for i, rest in runs if "requirements.txt" in rest and "pip install" in rest]
    wheel = [i for i, rest in runs if "pip wheel" in rest and ".whl" in rest]
    assert deps and wheel, runs
    assert copies["pyproject.toml"] < deps[0] < min(copies[d] for d in ("app", "static"))
    assert max(copies[d] for d in ("app", "controller", "hardware", "static")) < wheel[0]


def test_dependency_layer_reads_pyproject_dependencies() -> None:
    """The RUN of the dependency layer, executed here: it lists exactly [project] dependencies."""
    import subprocess
    import sys
    import tomllib

    (run,) = [r for k, r in instructions() if k == "RUN" and "requirements.txt" in r]
    extract = run.split("&&")[0].strip()
    code = shlex.split(extract.split(">")[0])[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    with (ROOT / "pyproject.toml").open("rb") as f:
        assert out == tomllib.load(f)["project"]["dependencies"]
