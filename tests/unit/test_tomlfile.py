"""controller.tomlfile: any bad TOML file gives one line naming the file, never a traceback."""

from __future__ import annotations

import pytest

from controller.tomlfile import MAX_TOML_DEPTH, TomlFileError, parse_toml


def test_a_good_document_parses() -> None:
    assert parse_toml(b'[feeder]\nport = "/dev/ttyUSB0"\n', "rig.toml") == {
        "feeder": {"port": "/dev/ttyUSB0"}
    }


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (b'[feeder]\nport = "\xff\xfe"\n', "not UTF-8 text (byte 0xff at offset 17)"),
        (b"[feeder\nport = 1\n", "not valid TOML"),
        (b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested"),
        (b"a = " + b"[" * 40 + b"]" * 40 + b"\n", f"limit {MAX_TOML_DEPTH}"),
        (b"[" + b".".join(b"k%d" % i for i in range(40)) + b"]\n", "nested 41 deep"),
        (b"# " + b"x" * (2 << 20) + b"\n", "bytes, more than"),
    ],
)
def test_a_bad_file_is_one_line_naming_it(data: bytes, words: str) -> None:
    with pytest.raises(TomlFileError) as info:
        parse_toml(data, "rig.toml")
    message = str(info.value)
    assert message.startswith("rig.toml: ") and "\n" not in message
    assert words in message


def test_an_integer_of_5001_digits_is_one_line_naming_the_line() -> None:
    """tomllib refuses it with a plain ValueError (Python's int-string limit), not its own."""
    data = b'[feeder]\nport = "x"\nticks_per_rev = ' + b"1" * 5001 + b"\n"
    with pytest.raises(TomlFileError) as info:
        parse_toml(data, "rig.toml")
    message = str(info.value)
    assert message.startswith("rig.toml: not valid TOML: ") and "\n" not in message
    assert "5001 digits" in message and "line 3" in message and len(message) < 200
