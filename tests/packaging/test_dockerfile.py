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


# Ports BlueOS core (1.1 .. 1.4) binds on the vehicle's host network: its nginx and helper
# (core/tools/nginx/nginx.conf, core/services/helper/main.py SKIP_PORTS, core/start-blueos-core)
BLUEOS_CORE_PORTS = {22, 80, 81, 2748, 2770, 5201, 5555, 5777, 6020, 6021, 6030, 6040, 7777}
BLUEOS_CORE_PORTS |= {8000, 8081, 8088, 8554, 9000, 9081, 9082, 9083, 9090, 9100, 9101, 9110}
BLUEOS_CORE_PORTS |= {9111, 9120, 9134, 14000, 14001, 14550, 27353}
CONSOLE_PORT = "9130"


def env() -> dict[str, str]:
    found: dict[str, str] = {}
    for keyword, rest in instructions():
        if keyword == "ENV":
            for token in shlex.split(rest):
                key, _, value = token.partition("=")
                found[key] = value
    return found


def test_one_console_port_that_blueos_core_does_not_use_and_health_check() -> None:
    ins = instructions()
    exposed = {p for keyword, rest in ins if keyword == "EXPOSE" for p in rest.split()}
    assert exposed == {CONSOLE_PORT}  # the 3D view comes through the console (/viewer/)
    assert env()["TETHER_PORT"] == CONSOLE_PORT
    assert int(CONSOLE_PORT) not in BLUEOS_CORE_PORTS
    assert "TETHER_VIEWER_PORT" not in env()  # internal, loopback, any free port
    checks = [rest for keyword, rest in ins if keyword == "HEALTHCHECK"]
    assert checks and "/api/v1/health" in checks[0] and "9130" in checks[0]


def test_numba_cache_and_rig_file_live_in_the_data_directory() -> None:
    e = env()
    assert e["NUMBA_CACHE_DIR"].startswith("/data/")  # compiled once, kept across restarts
    assert e["TETHER_PLANT"] == "hardware"  # the simulated plant is an explicit choice
    assert e["TETHER_RIG_CONFIG"] == "/data/rig.toml"


def test_single_worker_entry_point() -> None:
    cmds = [rest for keyword, rest in instructions() if keyword == "CMD"]
    assert json.loads(cmds[-1])[0] == "tetherctl"
    assert "--workers" not in cmds[-1]


def test_blueos_labels_parse_and_grant_ports_and_devices() -> None:
    found = labels()
    for key in ("version", "type", "tags", "company", "authors", "permissions", "requirements"):
        assert key in found, key
    for key in ("readme", "links"):  # per bluerobotics/BlueOS-Extensions-Repository
        assert key in found, key
    for key in ("tags", "company", "authors", "permissions", "links"):
        json.loads(found[key])
    permissions = json.loads(found["permissions"])
    assert set(permissions["ExposedPorts"]) == {f"{CONSOLE_PORT}/tcp"}
    host = permissions["HostConfig"]
    assert host["NetworkMode"] == "host"
    assert set(host.get("PortBindings", {})) <= {f"{CONSOLE_PORT}/tcp"}
    devices = host["Devices"]
    assert any(d["PathOnHost"].startswith("/dev/") for d in devices)
    assert host["Binds"] == ["/usr/blueos/extensions/tetherctl:/data"]
    links = json.loads(found["links"])
    assert {"source", "support"} <= set(links)
    assert found["readme"].startswith("https://") and found["readme"].endswith("README.md")


def test_version_label_comes_from_a_build_argument() -> None:
    ins = instructions()
    args = {rest.partition("=")[0] for keyword, rest in ins if keyword == "ARG"}
    assert "VERSION" in args
    assert labels()["version"] in ("$VERSION", "${VERSION}")


def test_rig_example_shipped_in_the_image_is_valid() -> None:
    """docker/rig.toml is the annotated example an operator copies to /data/rig.toml."""
    from hardware.config import load_config

    copies = [rest.split() for keyword, rest in instructions() if keyword == "COPY"]
    assert ["docker", "./docker"] in copies
    cfg = load_config(ROOT / "docker" / "rig.toml", environ={})
    assert cfg.feeder.port == "/dev/ttyUSB0"
    assert cfg.vehicle.mavlink == "udpin:0.0.0.0:14660"  # the endpoint docs/operator-guide.md adds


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
