"""The mode table (controller.mode_table, issue 19): one row per mode, and the rules that read
it agree with what each mode is documented to do (docs/control.md, "The modes")."""

from __future__ import annotations

import dataclasses

from controller.commands import Mode
from controller.config import ControllerConfig
from controller.mode_table import MODES, Drive, GapTarget, Need, Outer, spec
from controller.safety import InputVerdict, refusal_reason


def test_every_mode_has_exactly_one_row() -> None:
    assert set(MODES) == set(Mode)
    assert all(spec(m).mode is m for m in Mode)


def test_what_the_paper_s_modes_drive_and_need() -> None:
    powered = {m for m in Mode if spec(m).drive is Drive.POWERED}
    assert powered == {
        Mode.GAP,
        Mode.LENGTH,
        Mode.RELEASE,
        Mode.ROV_SPEED,
        Mode.GAP_PD,
        Mode.HYBRID,
    }
    assert {m for m in Mode if spec(m).drive is Drive.FREE} == {Mode.PASSIVE_TAUT}
    assert {m for m in Mode if spec(m).gap is Need.REQUIRED} == {Mode.GAP, Mode.GAP_PD, Mode.HYBRID}
    assert {m for m in Mode if spec(m).vehicle is Need.REQUIRED} == {Mode.ROV_SPEED}
    assert {m for m in Mode if spec(m).vehicle is Need.FALLBACK} == {Mode.GAP, Mode.HYBRID}
    assert {m for m in Mode if spec(m).auto_release} == {Mode.GAP, Mode.LENGTH}  # Figure 14's
    assert {m for m in Mode if spec(m).length is Need.REQUIRED} == {Mode.LENGTH, Mode.RELEASE}
    assert spec(Mode.GAP_PD).gap_target is GapTarget.FIXED
    assert spec(Mode.HYBRID).gap_target is GapTarget.MODEL_COMMAND
    # every powered mode has an outer loop of its own, and no other mode has one
    outers = [spec(m).outer for m in powered]
    assert Outer.NONE not in outers and len(set(outers)) == len(outers)
    assert all(spec(m).outer is Outer.NONE for m in set(Mode) - powered)
    assert [m for m in Mode if not spec(m).operator] == [Mode.RELEASE]  # a command of its own


def test_refusals_follow_the_table() -> None:
    """With every input stale, exactly the modes that do not drive the motor are allowed."""
    dead = InputVerdict(None, None, None, False, False, False, None)
    allowed = {m for m in Mode if not refusal_reason(m, dead, False, 0.3, 0.5, 3.0)}
    assert allowed == {m for m in Mode if not spec(m).powered}
    # feeder fresh, flex and vehicle stale: the modes that need neither the gap nor the ROV
    feeder_only = InputVerdict(0.0, None, None, True, False, False, None)
    allowed = {m for m in Mode if not refusal_reason(m, feeder_only, False, 0.3, 0.5, 3.0)}
    needs = {m for m in Mode if spec(m).gap is Need.REQUIRED or spec(m).vehicle is Need.REQUIRED}
    assert allowed == set(Mode) - needs


def test_every_configuration_section_is_validated() -> None:
    cfg = ControllerConfig()
    records = [k for k, v in cfg.to_dict().items() if isinstance(v, dict)]
    assert [name for name, _ in cfg.sections()] == records
    assert all(dataclasses.is_dataclass(section) for _, section in cfg.sections())
