"""The fast tier leaves out exactly the tests that need a real part beyond Python (issue 18):
every test file that uses a browser, the device emulators, simavr, MAVProxy or a wheel build
is listed in tests/conftest.py's NEEDS, so `scripts/test.sh --fast` needs none of them."""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import FAST_TIER, NEEDS, needs_of

ROOT = Path(__file__).resolve().parents[1]
# what a file's source says it uses -> the markers that cover it
USES = {
    r"^(from|import) playwright": {"browser"},
    r"^(from|import) hardware\.emulators": {"emulator", "mavproxy", "hil", "browser"},
    r"\"mavproxy\.py\"": {"mavproxy"},
    r"^(from|import) hardware\.firmware\.hil": {"hil"},
    r"\"pip\", \"wheel\"": {"wheel"},
}


def test_every_file_that_needs_a_real_part_is_marked() -> None:
    unmarked = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        if path.name == "conftest.py" or path == Path(__file__):
            continue
        rel = path.relative_to(ROOT).as_posix()
        text = path.read_text(encoding="utf-8")
        for pattern, markers in USES.items():
            if re.search(pattern, text, re.MULTILINE) and needs_of(rel) not in markers:
                unmarked.append(f"{rel}: {pattern}")
    assert not unmarked, unmarked


def test_the_fast_tier_expression_names_every_marker() -> None:
    assert FAST_TIER == "not (browser or emulator or hil or mavproxy or wheel)"
    assert needs_of("tests/browser/test_x.py") == "browser"
    assert needs_of("tests/unit/test_step.py") is None
    assert all((ROOT / p).exists() for p in NEEDS), [p for p in NEEDS if not (ROOT / p).exists()]
