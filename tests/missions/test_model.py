"""Mission documents: validation errors name the step index, the action and the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.missions.model import (
    MissionInvalid,
    ReleaseStep,
    WaitStep,
    load_mission,
    mission_schema,
    parse_mission,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "missions"


def errors_of(steps: list[object], **top: object) -> list[str]:
    doc = {"name": "t", "steps": steps, **top}
    with pytest.raises(MissionInvalid) as info:
        parse_mission(doc)
    return info.value.errors


@pytest.mark.parametrize(
    ("steps", "expected"),
    [
        (
            [{"action": "hold"}, {"action": "wait", "until": {"signal": "gap_m", "above": 0.5}}],
            "steps[1] (wait).timeout_s: required with until",
        ),
        (
            [{"action": "hold"}, {"action": "hold"}, {"action": "release", "length_m": -1}],
            "steps[2] (release).length_m: Input should be greater than 0",
        ),
        (
            [{"action": "set_mode", "mode": "gapp"}],
            "steps[0] (set_mode).mode: Input should be 'gap'",
        ),
        (
            [{"action": "hold"}, {"action": "jump"}],
            "steps[1].action: unknown action 'jump'",
        ),
        ([{"mode": "gap"}], "steps[0].action: Field required"),
        (
            [{"action": "wait", "duration_s": 3, "colour": "red"}],
            "steps[0] (wait).colour: Extra inputs are not permitted",
        ),
        (
            [{"action": "wait", "until": {"signal": "gap_m"}, "timeout_s": 4}],
            "steps[0] (wait).until: give 'above', 'below' or both",
        ),
        (
            [{"action": "wait", "until": {"signal": "speed", "above": 1}, "timeout_s": 4}],
            "steps[0] (wait).until.signal: Input should be 'gap_m', 'length_m' or 'depth_m'",
        ),
        (
            [{"action": "hold"}, {"action": "wait", "duration_s": float("inf")}],
            "steps[1] (wait).duration_s: Input should be a finite number",
        ),
        (
            [{"action": "drive_rov", "thrust": {"surge": 1.5}}],
            "steps[0] (drive_rov).thrust.surge: Input should be less than or equal to 1",
        ),
        (
            [{"action": "start_trajectory", "name": "zigzag"}],
            "steps[0] (start_trajectory).name: Input should be 'complex', 'linear' or 's_curve'",
        ),
        (
            [{"action": "set_current", "current_m_s": [0.1, 0.2]}],
            "steps[0] (set_current).current_m_s",
        ),
        ([{"action": "set_targets"}], "steps[0] (set_targets): set at least one of"),
    ],
)
def test_error_names_step_and_field(steps: list[object], expected: str) -> None:
    errs = errors_of(steps)
    assert any(e.startswith(expected) for e in errs), errs


def test_every_error_is_reported() -> None:
    errs = errors_of(
        [
            {"action": "hold"},
            {"action": "release", "length_m": 0},
            {"action": "wait", "duration_s": 1, "timeout_s": 3},
        ],
        name="",
    )
    assert errs[0].startswith("name: ")
    assert any(e.startswith("steps[1] (release).length_m") for e in errs)
    assert "steps[2] (wait).timeout_s: only with until" in errs


def test_empty_mission_refused() -> None:
    assert errors_of([]) == ["steps: List should have at least 1 item after validation, not 0"]


def test_release_default_timeout() -> None:
    step = ReleaseStep(action="release", length_m=2.0, speed_m_s=0.4)
    assert step.effective_timeout_s() == 3.0 * 2.0 / 0.4 + 5.0


def test_condition_logic() -> None:
    w = WaitStep.model_validate(
        {"action": "wait", "until": {"signal": "gap_m", "above": 0.5, "below": 0.9}, "timeout_s": 2}
    )
    assert w.until is not None
    assert [w.until.holds(v) for v in (None, 0.49, 0.5, 0.7, 0.9, 0.91, float("nan"))] == [
        False, False, True, True, True, False, False,
    ]  # fmt: skip


def test_schema_lists_every_action() -> None:
    schema = mission_schema()
    text = json.dumps(schema)
    for action in ("set_mode", "set_targets", "wait", "release", "hold", "drive_rov",
                   "start_trajectory", "set_current"):  # fmt: skip
        assert f'"const": "{action}"' in text, action
    assert schema["title"] == "tetherctl mission"
    assert "steps" in schema["required"]


@pytest.mark.parametrize("name", ["linear.json", "s_curve.json", "complex.json"])
def test_examples_validate(name: str) -> None:
    m = load_mission(EXAMPLES / name)
    assert m.sim_only and m.steps[-1].action == "hold"
    assert any(
        s.action == "start_trajectory" and s.name == name.removesuffix(".json") for s in m.steps
    )


def test_bad_json_file(tmp_path: Path) -> None:
    p = tmp_path / "m.json"
    p.write_text('{"name": "x", "steps": [}')
    with pytest.raises(MissionInvalid, match=r"m\.json: not JSON"):
        load_mission(p)


def test_set_mode_release_is_refused() -> None:
    """Only a release step starts a release (as REST's ModeIn sends it to POST /release)."""
    errs = errors_of([{"action": "set_mode", "mode": "release"}])
    assert errs == ["steps[0] (set_mode).mode: use a release step for a cable release"], errs


def _constraints(schema: dict[str, object]) -> dict[str, object]:
    """The numeric bounds of one property of a JSON schema (through an Optional's anyOf)."""
    keys = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "type")
    found = {k: schema[k] for k in keys if k in schema}
    for alt in schema.get("anyOf", []):  # type: ignore[attr-defined]
        if alt.get("type") != "null":
            found.update({k: alt[k] for k in keys if k in alt})
    return found


@pytest.mark.parametrize(
    ("step", "rest", "fields"),
    [
        ("SetModeStep", "ModeIn", ["target_length_m"]),
        (
            "SetTargetsStep",
            "TargetsIn",
            ["gap_override_m", "target_length_m", "max_line_speed_m_s"],
        ),
        ("ReleaseStep", "ReleaseIn", ["length_m", "speed_m_s"]),
    ],
)
def test_mission_steps_have_the_bounds_of_rest(step: str, rest: str, fields: list[str]) -> None:
    from app.api import schemas
    from app.missions import model

    mission_props = getattr(model, step).model_json_schema()["properties"]
    rest_props = getattr(schemas, rest).model_json_schema()["properties"]
    for name in fields:
        assert _constraints(mission_props[name]) == _constraints(rest_props[name]), name
        assert _constraints(mission_props[name]).get("maximum") is not None, name


@pytest.mark.parametrize(
    "step",
    [
        {"action": "set_targets", "max_line_speed_m_s": 9.0},
        {"action": "set_targets", "target_length_m": 5000.0},
        {"action": "set_mode", "mode": "length", "target_length_m": 5000.0},
        {"action": "release", "length_m": 2.0, "speed_m_s": 9.0},
        {"action": "set_targets", "gap_override_m": 1.5},
    ],
)
def test_values_rest_refuses_are_refused_in_a_mission(step: dict[str, object]) -> None:
    errs = errors_of([step])
    assert len(errs) == 1 and errs[0].startswith(f"steps[0] ({step['action']})."), errs
