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


def test_numba_kernels_are_compiled_into_the_image_and_the_rig_file_lives_in_data() -> None:
    """Issue 18: the first start after an install or an update is a warm one. The kernels are
    compiled at build time, after the wheel is installed, into a cache outside the data volume
    (a bind of /data would hide it) that the unprivileged user owns; for a generic CPU, so the
    cache is valid on every machine of the image's architecture."""
    e = env()
    assert not e["NUMBA_CACHE_DIR"].startswith("/data")
    assert e["NUMBA_CPU_NAME"] == "generic"
    (run,) = [r for k, r in instructions() if k == "RUN" and "app.runtime.warmup" in r]
    steps = [step.strip() for step in run.split("&&")]
    warm = next(i for i, step in enumerate(steps) if "app.runtime.warmup" in step)
    installed = next(i for i, step in enumerate(steps) if "pip install" in step and ".whl" in step)
    assert installed < warm
    assert any("chown" in step and "$NUMBA_CACHE_DIR" in step for step in steps[warm:])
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
    """Not editable (the wheel carries the dashboard); the dependencies are installed from the
    lock's runtime part alone, with hashes and without resolving anything, before the code is
    copied, so a code change reuses that layer."""
    ins = instructions()
    runs = [(i, rest) for i, (keyword, rest) in enumerate(ins) if keyword == "RUN"]
    assert not any(re.search(r"pip install[^&]*\s-e\s", rest) for _, rest in runs)
    copies = {rest.split()[0]: i for i, (keyword, rest) in enumerate(ins) if keyword == "COPY"}
    deps = [i for i, rest in runs if "requirements.txt" in rest and "pip install" in rest]
    wheel = [i for i, rest in runs if "pip wheel" in rest and ".whl" in rest]
    assert deps and wheel, runs
    (dep_run,) = [rest for i, rest in runs if i == deps[0]]
    assert "--require-hashes" in dep_run and "--no-deps" in dep_run
    assert copies["docker/requirements.txt"] < deps[0] < min(copies[d] for d in ("app", "static"))
    assert max(copies[d] for d in ("app", "controller", "hardware", "static")) < wheel[0]


def test_dependency_layer_is_the_runtime_part_of_the_lock() -> None:
    """docker/requirements.txt pins every [project] dependency, each with its hashes, and nothing
    of the test tools (scripts/lock.sh --check compares it with ``uv export`` in CI)."""
    import tomllib

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    text = (ROOT / "docker" / "requirements.txt").read_text(encoding="utf-8")
    entries = re.sub(r"\\\n", " ", text).splitlines()
    pinned = {}
    for line in entries:
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        requirement, *hashes = line.split(" --hash=")
        req = Requirement(requirement.strip())
        assert hashes and all(h.strip().startswith("sha256:") for h in hashes), line[:80]
        assert [s.operator for s in req.specifier] == ["=="], line[:80]
        pinned[canonicalize_name(req.name)] = req
    with (ROOT / "pyproject.toml").open("rb") as f:
        project = tomllib.load(f)["project"]
    for dependency in project["dependencies"]:
        assert canonicalize_name(Requirement(dependency).name) in pinned, dependency
    for tool in project["optional-dependencies"]["test"]:
        name = canonicalize_name(Requirement(tool).name)
        assert name not in pinned or name == "httpx", tool  # httpx is a runtime dependency too
