"""PUT/PATCH /config accept only what the hardware can do (issue 10, finding 6): the declared
bounds of controller/config.py and controller/params.py, complete documents, strict types, the
rig's facts (feeder geometry, loop rate) unchangeable, and the same rules for the persisted file."""

from __future__ import annotations

import copy
import json
import logging
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP

CONFIG = "/api/v1/config"


def current(client: TestClient) -> dict[str, Any]:
    r = client.get(CONFIG, headers=OP)
    assert r.status_code == 200, r.text
    return r.json()  # type: ignore[no-any-return]


def edited(cfg: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """A deep copy of ``cfg`` with ``section__field=value`` (or ``field=value``) applied."""
    out = copy.deepcopy(cfg)
    for key, value in changes.items():
        if "__" in key:
            section, name = key.split("__")
            out[section][name] = value
        else:
            out[key] = value
    return out


def put(client: TestClient, version: int, config: Any) -> Any:
    return client.put(CONFIG, json={"version": version, "config": config}, headers=OP)


def locs(r: Any) -> list[str]:
    return [".".join(str(p) for p in e["loc"]) for e in r.json()["detail"]]


# What the attack of finding 6 sent, each one field of a complete, otherwise valid document;
# the feeder ones are also rig facts, which is a second reason to refuse them.
BEYOND_THE_HARDWARE = [
    pytest.param(
        {"feeder__max_line_speed_m_s": 20.0, "limits__max_line_speed_m_s": 20.0},
        "max_line_speed_m_s",
        id="line-speed-20",
    ),
    pytest.param({"feeder__wheel_radius_m": 5.0}, "wheel_radius_m", id="wheel-5m"),
    pytest.param({"feeder__ticks_per_rev": 10**30}, "ticks_per_rev", id="ticks-1e30"),
    pytest.param({"loop_hz": 1000.0}, "loop_hz", id="loop-1000hz"),
    pytest.param({"staleness__feeder_max_age_s": 60.0}, "feeder_max_age_s", id="stale-60s"),
    pytest.param({"staleness__flex_max_age_s": 60.0}, "flex_max_age_s", id="flex-stale-60s"),
    pytest.param({"stall__enabled": False}, "enabled", id="stall-off"),
    pytest.param({"limits__max_length_m": 10_000.0}, "max_length_m", id="length-10km"),
    pytest.param({"limits__max_length_m": 26.0}, "max_length_m", id="length-past-tether"),
]


@pytest.mark.parametrize(("changes", "field"), BEYOND_THE_HARDWARE)
def test_put_refuses_what_the_hardware_cannot_do(
    client: TestClient, settings_factory: Callable[..., Settings], changes: Any, field: str
) -> None:
    before = current(client)
    r = put(client, before["version"], edited(before["config"], **changes))
    assert r.status_code == 422, r.text
    assert field in r.text
    after = current(client)
    assert after == before  # nothing applied
    assert not (settings_factory().data_dir / "controller-config.json").exists()  # nor persisted


def test_an_empty_config_is_not_a_reset_to_defaults(client: TestClient) -> None:
    before = current(client)
    r = put(client, before["version"], {})
    assert r.status_code == 422, r.text
    missing = {loc.split(".")[-1] for loc in locs(r)}
    assert {"loop_hz", "feeder", "gains", "limits", "staleness", "stall"} <= missing
    assert all(e["msg"] == "Field required" for e in r.json()["detail"])
    # one field short is refused too, naming it
    cfg = copy.deepcopy(before["config"])
    del cfg["gains"]["gap_kp_1_s"]
    r = put(client, before["version"], cfg)
    assert r.status_code == 422 and locs(r) == ["body.config.gains.gap_kp_1_s"], r.text
    assert current(client) == before


@pytest.mark.parametrize(
    ("changes", "loc"),
    [
        pytest.param({"gains__gap_kp_1_s": "3"}, "gains.gap_kp_1_s", id="string-for-float"),
        pytest.param({"gains__gap_kp_1_s": True}, "gains.gap_kp_1_s", id="bool-for-float"),
        pytest.param({"feeder__ticks_per_rev": 2048.0}, "feeder.ticks_per_rev", id="float-for-int"),
        pytest.param({"release__auto_enabled": 1}, "release.auto_enabled", id="int-for-bool"),
        pytest.param({"limits__max_length_m": None}, "limits.max_length_m", id="null"),
    ],
)
def test_types_are_strict(client: TestClient, changes: Any, loc: str) -> None:
    before = current(client)
    r = put(client, before["version"], edited(before["config"], **changes))
    assert r.status_code == 422, r.text
    assert f"body.config.{loc}" in locs(r)
    assert current(client) == before


def test_an_integer_is_a_number(client: TestClient) -> None:
    before = current(client)
    r = put(client, before["version"], edited(before["config"], gains__gap_kp_1_s=2))
    assert r.status_code == 200, r.text
    assert current(client)["config"]["gains"]["gap_kp_1_s"] == 2.0


@pytest.mark.parametrize(
    "changes",
    [
        pytest.param({"feeder__wheel_radius_m": 0.05}, id="wheel"),
        pytest.param({"feeder__ticks_per_rev": 4096}, id="encoder"),
        pytest.param({"feeder__max_line_speed_m_s": 1.0}, id="motor"),
        pytest.param({"feeder__tether_length_m": 20.0}, id="tether"),
        pytest.param({"loop_hz": 50.0}, id="loop-rate"),
    ],
)
def test_rig_facts_are_not_tunables(client: TestClient, changes: Any) -> None:
    """Values the hardware could do, but the rig (file or scenario) says what it has."""
    before = current(client)
    r = put(client, before["version"], edited(before["config"], **changes))
    assert r.status_code == 422, r.text
    (field,) = (k.replace("__", ".") for k in changes)
    (err,) = r.json()["detail"]
    assert err["loc"] == ["body", "config", *field.split(".")]
    assert "set by the rig; edit the rig file" in err["msg"]
    assert current(client) == before


def test_tunable_limits_are_bounded_by_the_rig(client: TestClient) -> None:
    before = current(client)
    feeder = before["config"]["feeder"]
    r = put(
        client,
        0,
        edited(before["config"], limits__max_line_speed_m_s=1.1 * feeder["max_line_speed_m_s"]),
    )
    assert r.status_code == 422 and "feeder.max_line_speed_m_s" in r.text, r.text
    r = put(client, 0, edited(before["config"], limits__max_length_m=feeder["tether_length_m"] + 1))
    assert r.status_code == 422 and "feeder.tether_length_m" in r.text, r.text
    r = put(client, 0, edited(before["config"], limits__max_length_m=feeder["tether_length_m"]))
    assert r.status_code == 200, r.text


def test_patch_merges_onto_the_current_config(
    client: TestClient, settings_factory: Callable[..., Settings]
) -> None:
    before = current(client)
    r = client.patch(
        CONFIG, json={"version": 0, "config": {"gains": {"gap_kp_1_s": 2.5}}}, headers=OP
    )
    assert r.status_code == 200, r.text
    assert r.json()["version"] == 1
    want = edited(before["config"], gains__gap_kp_1_s=2.5)
    assert r.json()["config"] == want and current(client)["config"] == want
    persisted = json.loads((settings_factory().data_dir / "controller-config.json").read_text())
    assert persisted == {"version": 1, "config": want}
    # RFC 7396 media type; the same version check
    r = client.patch(
        CONFIG,
        content=json.dumps({"version": 0, "config": {"gains": {"gap_kp_1_s": 2.0}}}),
        headers={**OP, "Content-Type": "application/merge-patch+json"},
    )
    assert r.status_code == 409 and r.json()["current_version"] == 1, r.text
    # the same validation: bounds, strict types, rig facts, cross-field rules, completeness
    for patch, needle in (
        ({"gains": {"gap_kp_1_s": 99.0}}, "gap_kp_1_s"),
        ({"gains": {"gap_kp_1_s": "3"}}, "gap_kp_1_s"),
        ({"feeder": {"wheel_radius_m": 0.05}}, "set by the rig"),
        ({"stall": {"enabled": False}}, "enabled"),
        ({"limits": {"max_length_m": 0.5}}, "max_length_m"),
        ({"gains": {"gap_kp_1_s": None}}, "gap_kp_1_s"),  # null removes: incomplete
        ({"gains": {"nope": 1.0}}, "nope"),
        ({"gains": 3}, "gains"),
    ):
        r = client.patch(CONFIG, json={"version": 1, "config": patch}, headers=OP)
        assert r.status_code == 422 and needle in r.text, (patch, r.text)
    r = client.patch(CONFIG, json={"version": 1, "config": [1]}, headers=OP)
    assert r.status_code == 422, r.text
    assert current(client) == {"version": 1, "config": want}


def test_openapi_shows_the_bounds(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]
    gains = schemas["Gains"]["properties"]["gap_kp_1_s"]
    assert gains["exclusiveMinimum"] == 0.0 and gains["maximum"] == 50.0
    feeder = schemas["FeederParams"]["properties"]
    assert feeder["wheel_radius_m"]["minimum"] == 0.005
    assert feeder["wheel_radius_m"]["maximum"] == 0.5
    assert feeder["ticks_per_rev"]["type"] == "integer"
    assert feeder["ticks_per_rev"]["minimum"] == 1
    assert "set by the rig" in feeder["wheel_radius_m"]["description"]
    staleness = schemas["Staleness"]["properties"]
    assert staleness["feeder_max_age_s"]["maximum"] == 1.0
    assert schemas["StallConfig"]["properties"]["enabled"]["const"] is True
    top = schemas["ControllerConfig"]
    assert top["properties"]["loop_hz"]["maximum"] == 200.0
    assert set(top["required"]) == set(top["properties"])  # complete documents only
    assert set(schemas["Gains"]["required"]) == set(schemas["Gains"]["properties"])
    put_body = spec["paths"]["/api/v1/config"]["put"]["requestBody"]
    assert "ConfigIn" in json.dumps(put_body)
    assert "patch" in spec["paths"]["/api/v1/config"]


def test_the_persisted_file_obeys_the_same_rules(
    settings_factory: Callable[..., Settings], caplog: pytest.LogCaptureFixture
) -> None:
    settings = settings_factory()
    with TestClient(create_app(settings)) as client:
        good = current(client)["config"]
    path = settings.data_dir / "controller-config.json"
    for bad in (
        edited(good, gains__gap_kp_1_s="2.5"),  # a string for a number
        edited(good, staleness__feeder_max_age_s=60.0),  # past the declared bound
        edited(good, feeder__wheel_radius_m=0.05),  # not this rig's wheel
        {"gains": good["gains"]},  # incomplete
    ):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"version": 4, "config": bad}))
        caplog.clear()
        with (
            caplog.at_level(logging.WARNING, logger="app.api.main"),
            TestClient(create_app(settings)) as client,
        ):
            assert current(client)["config"] == good, bad
        lines = [r for r in caplog.records if "persisted config" in r.getMessage()]
        assert len(lines) == 1 and "\n" not in lines[0].getMessage(), lines
