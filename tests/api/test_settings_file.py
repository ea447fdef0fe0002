"""`tetherctl serve --settings FILE` (issue 19): any bad settings file is one line naming the
file (and the field, when it is one field's value), exit code 2, as for the rig file; never a
traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.api import settings as console_settings

# case -> (file content, words the one line must hold besides the file's name)
BAD_FILES: dict[str, tuple[bytes, tuple[str, ...]]] = {
    "bad-utf8": (b'host = "\xff"\n', ("not UTF-8",)),
    "deep": (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", ("nested",)),
    "int-5001-digits": (b"port = " + b"1" * 5001 + b"\n", ("not valid TOML", "digits")),
    "nan": (b"loop_hz = nan\n", ("loop_hz:", "finite")),
    "inf": (b"ws_rate_hz = inf\n", ("ws_rate_hz:", "finite")),
    "wrong-type": (b'scene_rate_hz = "fast"\n', ("scene_rate_hz:", "number")),
    "out-of-bounds": (b"port = 70000\n", ("port:", "65535")),
    "unknown-key": (b"prot = 8000\n", ("prot:",)),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_serve_with_any_bad_settings_file_prints_one_line_and_exits_2(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from app.cli.main import main

    monkeypatch.delenv("TETHER_PLANT", raising=False)
    content, words = BAD_FILES[case]
    path = tmp_path / "console.toml"
    path.write_bytes(content)
    code = main(["serve", "--sim", "--settings", str(path), "--data-dir", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"tetherctl serve: error: --settings: {path}: "), err
    for word in words:
        assert word in err, err


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_load_settings_says_one_line_naming_the_file(tmp_path: Path, case: str) -> None:
    content, words = BAD_FILES[case]
    path = tmp_path / "console.toml"
    path.write_bytes(content)
    with pytest.raises(console_settings.SettingsError) as info:
        console_settings.load_settings(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert len(message) < 300, message
    for word in words:
        assert word in message, message


def test_a_bad_value_from_elsewhere_does_not_blame_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "console.toml"
    path.write_text("port = 9001\n")
    monkeypatch.setenv("TETHER_WS_RATE_HZ", "0")
    with pytest.raises(console_settings.SettingsError) as info:
        console_settings.load_settings(path)
    assert str(info.value).startswith("ws_rate_hz: "), str(info.value)
    monkeypatch.delenv("TETHER_WS_RATE_HZ")
    with pytest.raises(console_settings.SettingsError) as info:
        console_settings.load_settings(path, port=0)  # an explicit value (an option) wins
    assert str(info.value).startswith("port: "), str(info.value)
    assert console_settings.load_settings(path).port == 9001
