"""The declared bounds of the controller configuration (controller/config.py, params.py): what
the hardware can do, declared once on the dataclasses and checked by one generic checker."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from typing import Any

import pytest

from controller import config as config_module
from controller import params as params_module
from controller.config import (
    ControllerConfig,
    Gains,
    Limits,
    ReleaseConfig,
    Staleness,
    StallConfig,
)
from controller.params import FeederParams

CFG = ControllerConfig()
SECTIONS: dict[str, type[Any]] = {
    f.name: type(getattr(CFG, f.name))
    for f in dataclasses.fields(CFG)
    if dataclasses.is_dataclass(getattr(CFG, f.name))
}


def with_feeder(**changes: Any) -> ControllerConfig:
    return replace(CFG, feeder=replace(CFG.feeder, **changes))


@pytest.mark.parametrize(
    ("build", "message"),
    [
        pytest.param(
            lambda: with_feeder(wheel_radius_m=5.0),
            r"feeder\.wheel_radius_m must be <= 0\.5 \(got 5\.0\)",
            id="wheel-5m",
        ),
        pytest.param(
            lambda: with_feeder(wheel_radius_m=0.001),
            r"feeder\.wheel_radius_m must be >= 0\.005",
            id="wheel-1mm",
        ),
        pytest.param(
            lambda: with_feeder(ticks_per_rev=10**30),
            r"feeder\.ticks_per_rev must be <= 1000000",
            id="ticks-1e30",
        ),
        pytest.param(
            lambda: with_feeder(ticks_per_rev=0),
            r"feeder\.ticks_per_rev must be >= 1",
            id="ticks-0",
        ),
        pytest.param(
            lambda: with_feeder(max_line_speed_m_s=20.0),
            r"feeder\.max_line_speed_m_s must be <= 5\.0",
            id="motor-20m-s",
        ),
        pytest.param(
            lambda: replace(CFG, loop_hz=1000.0), r"loop_hz must be <= 200\.0", id="loop-1000hz"
        ),
        pytest.param(
            lambda: Staleness(feeder_max_age_s=60.0),
            r"staleness\.feeder_max_age_s must be <= 1\.0",
            id="feeder-stale-60s",
        ),
        pytest.param(
            lambda: Staleness(flex_max_age_s=60.0),
            r"staleness\.flex_max_age_s must be <= 2\.0",
            id="flex-stale-60s",
        ),
        pytest.param(
            lambda: Staleness(vehicle_max_age_s=60.0),
            r"staleness\.vehicle_max_age_s must be <= 10\.0",
            id="vehicle-stale-60s",
        ),
        pytest.param(
            lambda: StallConfig(enabled=False),  # type: ignore[arg-type]
            r"stall\.enabled must be true",
            id="stall-off",
        ),
        pytest.param(
            lambda: StallConfig(time_s=60.0),
            r"stall\.time_s must be <= 2\.0",
            id="stall-after-a-minute",
        ),
        pytest.param(
            lambda: StallConfig(pwm=1.0), r"stall\.pwm must be <= 0\.5", id="stall-only-at-full-pwm"
        ),
        pytest.param(
            lambda: Limits(max_length_m=10_000.0),
            r"limits\.max_length_m must be <= 1000\.0",
            id="length-10km",
        ),
        pytest.param(
            lambda: replace(CFG, limits=replace(CFG.limits, max_length_m=26.0)),
            r"limits\.max_length_m \(26\.0\) must be <= feeder\.tether_length_m \(25\.0\)",
            id="length-past-tether",
        ),
        pytest.param(
            lambda: ReleaseConfig(max_speed_m_s=20.0),
            r"release\.max_speed_m_s must be <= 5\.0",
            id="release-20m-s",
        ),
    ],
)
def test_values_the_hardware_cannot_do_are_refused(build: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cfg = build()
        if isinstance(cfg, ControllerConfig):
            cfg.validate()


def test_messages_keep_their_format() -> None:
    with pytest.raises(ValueError, match=r"^gains\.gap_kp_1_s must be > 0\.0 \(got -1\.0\)$"):
        Gains(gap_kp_1_s=-1.0)
    with pytest.raises(ValueError, match=r"^gains\.gap_feedforward must be >= 0\.0 \(got -1\.0\)$"):
        Gains(gap_feedforward=-1)  # an int is a number
    with pytest.raises(ValueError, match=r"^gains\.gap_kp_1_s must be a number \(got '3'\)$"):
        Gains(gap_kp_1_s="3")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^gains\.gap_kp_1_s must be a number \(got True\)$"):
        Gains(gap_kp_1_s=True)
    with pytest.raises(ValueError, match=r"^limits\.brake_after_s must be finite \(got nan\)$"):
        Limits(brake_after_s=math.nan)
    with pytest.raises(
        ValueError, match=r"^feeder\.ticks_per_rev must be an integer \(got 2\.5\)$"
    ):
        with_feeder(ticks_per_rev=2.5).validate()  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=r"^feeder\.ticks_per_rev must be an integer \(got True\)$"
    ):
        with_feeder(ticks_per_rev=True).validate()
    with pytest.raises(ValueError, match=r"^release\.auto_enabled must be true or false"):
        ReleaseConfig(auto_enabled=1)  # type: ignore[arg-type]


def test_every_field_has_declared_bounds() -> None:
    """No number escapes the declaration: each field of every section is bounded on both sides
    (or is a flag), and the checker reads exactly those bounds."""
    for cls in (ControllerConfig, *SECTIONS.values()):
        bounds = config_module.declared_bounds(cls)
        for f in dataclasses.fields(cls):
            if f.name in SECTIONS:
                assert f.name not in bounds
                continue
            b = bounds[f.name]
            if b.kind is bool:
                continue
            assert b.lo is not None and b.hi is not None, f"{cls.__name__}.{f.name}"
            assert b.kind in (int, float), f"{cls.__name__}.{f.name}"


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_each_bound_is_enforced_on_both_sides(section: str) -> None:
    """Just past each declared bound is refused, naming the field; at a closed bound it passes
    the field's own check (a cross-field rule may still refuse it, naming another field)."""
    cls = SECTIONS[section]
    base = getattr(CFG, section)
    for name, b in config_module.declared_bounds(cls).items():
        if b.kind is bool:
            continue
        assert b.lo is not None and b.hi is not None
        step = 1 if b.kind is int else max(1e-9, 1e-6 * abs(b.hi - b.lo))
        lo_bad = b.lo if b.lo_open else b.lo - step
        hi_bad = b.hi if b.hi_open else b.hi + step
        for bad in (lo_bad, hi_bad, math.nan, math.inf, "1"):
            if b.kind is int and isinstance(bad, float):
                bad = int(bad) if math.isfinite(bad) else bad
            with pytest.raises(ValueError, match=rf"^{section}\.{name} must be"):
                replace(CFG, **{section: replace(base, **{name: bad})}).validate()


def test_ticks_per_rev_range_is_the_protocols() -> None:
    from hardware import framing

    assert framing.TICKS_PER_REV_RANGE is params_module.TICKS_PER_REV_RANGE
    b = config_module.declared_bounds(FeederParams)["ticks_per_rev"]
    assert (b.lo, b.hi) == params_module.TICKS_PER_REV_RANGE


def test_the_tether_must_fit_the_encoder_count() -> None:
    """The board counts ticks in an int32 (docs/feeder-protocol.md, FB): a tether whose length
    is more ticks than that would wrap the count."""
    ok = with_feeder(ticks_per_rev=1_000_000, wheel_radius_m=0.005, tether_length_m=60.0)
    ok.validate()
    with pytest.raises(ValueError, match=r"feeder\.tether_length_m .* int32"):
        replace(
            CFG,
            feeder=replace(ok.feeder, tether_length_m=100.0),
            limits=replace(CFG.limits, max_length_m=25.0),
        ).validate()


def test_defaults_and_the_evaluation_configs_are_valid() -> None:
    CFG.validate()
    replace(CFG, loop_hz=100.0).validate()
    replace(CFG, loop_hz=200.0).validate()
    with_feeder(wheel_radius_m=0.02, ticks_per_rev=100).validate()  # tests/sim/test_plant.py
    with_feeder(ticks_per_rev=4096, wheel_radius_m=0.05).validate()  # tests/hardware rig


def _interval(b: Any) -> str:
    if b.kind is bool:
        return "true" if b.only == (True,) else "true/false"

    def g(x: float) -> str:
        return str(x) if isinstance(x, int) else f"{x:g}"

    return f"{'(' if b.lo_open else '['}{g(b.lo)}, {g(b.hi)}{')' if b.hi_open else ']'}"


def test_the_bounds_table_of_the_docs_is_the_declarations() -> None:
    """docs/control.md "Bounds" lists every declared field once, with its declared bound, and
    marks exactly the rig's facts."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "control.md").read_text("utf-8")
    table = text.split("## Bounds", 1)[1].split("\n## ", 1)[0]
    declared: dict[str, Any] = dict(config_module.declared_bounds(ControllerConfig))
    rig = {n for n in config_module.set_by_rig(ControllerConfig) if n not in SECTIONS}
    for section, cls in SECTIONS.items():
        declared |= {f"{section}.{n}": b for n, b in config_module.declared_bounds(cls).items()}
        if section in config_module.set_by_rig(ControllerConfig):
            rig |= {f"{section}.{n}" for n in config_module.declared_bounds(cls)}
    seen: dict[str, str] = {}
    marked: set[str] = set()
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`([a-z_.0-9]+)`", cells[0])
        for name in names:
            assert name not in seen, f"{name} twice"
            seen[name] = cells[1]
            if "**rig**" in cells[0]:
                marked.add(name)
    assert set(seen) == set(declared)
    for name, cell in seen.items():
        assert cell.startswith(_interval(declared[name])), (name, cell, _interval(declared[name]))
    assert marked == rig
