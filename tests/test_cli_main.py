"""The ``tetherctl`` dispatcher: one argparse tree (commands, bench's targets, runs' and
mission's actions), one-line usage errors, --version, and a tree that loads no heavy module."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib.metadata import version

import pytest

from app.cli.main import build_parser, main

HEAVY = ("numpy", "scipy", "numba", "matplotlib", "fastapi", "uvicorn", "viser", "pydantic",
         "httpx", "tqdm", "serial", "pymavlink", "pyarrow", "asyncio")  # fmt: skip


def test_building_the_tree_imports_no_heavy_module() -> None:
    code = (
        "import json, sys\n"
        "from app.cli.main import build_parser\n"
        "build_parser()\n"
        f"print(json.dumps(sorted(m for m in {list(HEAVY)!r} if m in sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert json.loads(out) == []


def test_one_tree_with_sub_sub_commands() -> None:
    parser = build_parser()
    args = parser.parse_args(["bench", "plant", "--repeats", "2"])
    assert (args.command, args.target, args.repeats) == ("bench", "plant", 2)
    assert args.handler.__name__ == "plant_run"
    assert parser.parse_args(["bench", "loop"]).handler.__name__ == "loop_run"
    args = parser.parse_args(["runs", "--data-dir", "d", "export", "latest"])
    assert (args.action, args.run) == ("export", "latest")  # RUN is not the handler
    assert parser.parse_args(["mission", "schema"]).action == "schema"


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"tetherctl {version('tetherctl')}"


@pytest.mark.parametrize(
    ("argv", "prefix"),
    [
        (["nonsense"], "tetherctl: error: argument COMMAND: invalid choice"),
        (["bench"], "tetherctl bench: error: the following arguments are required: TARGET"),
        (["bench", "turbo"], "tetherctl bench: error: argument TARGET: invalid choice"),
        (["runs", "list", "--bogus"], "tetherctl: error: unrecognized arguments: --bogus"),
        (["evaluate"], "tetherctl evaluate: error: the following arguments are required: --out"),
    ],
)
def test_usage_errors_are_one_line(
    argv: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(prefix) and captured.err.count("\n") == 1
