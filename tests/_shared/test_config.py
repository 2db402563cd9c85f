"""Reading YAML (vcnav_perception/_shared/config.py, errors.py): the YAML 1.2 way, refusing what
would be misread or would expand beyond bounds (issue 11, "Silent misreads" and "Resource
bombs"), with one bounded line per error."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from hostile import alias_bomb

from vcnav_perception._shared.config import Fields, read_yaml
from vcnav_perception._shared.errors import InputError, shown
from vcnav_perception._shared.limits import LIMITS


def _read(tmp_path: Path, text: str) -> dict:
    path = tmp_path / "c.yaml"
    path.write_text(text, encoding="utf-8")
    return read_yaml(path)


def _number_error(tmp_path: Path, text: str, **kw) -> str:
    f = Fields(_read(tmp_path, f"x: {text}\n"), "c.yaml")
    with pytest.raises(InputError) as info:
        f.number("x", **kw)
    return str(info.value)


# ------------------------------------------------------------------------- YAML 1.2 numbers
@pytest.mark.parametrize(
    ("text", "value"),
    [("17", 17), ("-3", -3), ("+0", 0), ("0.5", 0.5), ("1e3", 1000.0), ("2E-2", 0.02),
     (".5", 0.5), ("1.", 1.0), ("-.inf", -np.inf), ("true", True), ("False", False),
     ("~", None), ("null", None), ("", None), ("'017'", "017")],
)  # fmt: skip
def test_yaml_12_core_values(tmp_path, text, value):
    assert _read(tmp_path, f"x: {text}\n")["x"] == value


@pytest.mark.parametrize(
    ("text", "yaml11"),
    [("017", "15"), ("0_1", "1"), ("0x1", "1"), ("1:30", "90"), ("yes", "True"),
     ("no", "False"), ("on", "True"), ("off", "False"), ("1_000.5", "1000.5")],
)  # fmt: skip
def test_yaml_11_numbers_and_booleans_are_text_and_refused_with_a_hint(tmp_path, text, yaml11):
    """``seed: 017`` read as 15, ``dt: 0_1`` as 1, ``0x1`` / ``yes`` as numbers (issue 11)."""
    assert _read(tmp_path, f"x: {text}\n")["x"] == text  # text in YAML 1.2
    message = _number_error(tmp_path, text)
    assert message.startswith("c.yaml: x: must be a number, got ")
    assert f"YAML 1.1 reads it as {yaml11}" in message
    f = Fields(_read(tmp_path, f"x: {text}\n"), "c.yaml")
    with pytest.raises(InputError, match=r"must be true or false.*YAML 1\.1"):
        f.boolean("x")


@pytest.mark.parametrize("text", ["'640'", '"017"', "'yes'"])
def test_a_quoted_value_is_text_in_both_yaml_versions_so_no_yaml_11_note(tmp_path, text):
    message = _number_error(tmp_path, text)
    assert message == f"c.yaml: x: must be a number, got {text[1:-1]!r}"
    assert _read(tmp_path, f"x: {text}\n")["x"] == text[1:-1]


def test_octal_hex_and_binary_forms_are_not_numbers(tmp_path):
    for text in ("0o17", "0b101", "0x1F"):
        assert "must be a number" in _number_error(tmp_path, text)


@pytest.mark.parametrize(
    ("text", "words"),
    [("!!int 0x1", "not a YAML 1.2 decimal integer"), ("!!float abc", "not a YAML 1.2"),
     ("!!timestamp 2001-12-14", "unsupported tag"), ("!!binary aGk=", "unsupported tag"),
     ("!!set {a}", "unsupported tag"), ("!!python/object:os.system x", "unsupported tag"),
     ("!foo 3", "unsupported tag"), ("!!merge 3", "unsupported tag")],
)  # fmt: skip
def test_tags_beyond_the_core_ones_are_refused(tmp_path, text, words):
    with pytest.raises(InputError, match=f"c.yaml: line 1: refused: .*{words}"):
        _read(tmp_path, f"x: {text}\n")


def test_400_digit_integers_are_refused_at_their_line(tmp_path):
    """``OverflowError`` from a 400-digit integer (issue 11)."""
    with pytest.raises(InputError, match=r"line 2: refused: an integer of 400 digits"):
        _read(tmp_path, "a: 1\nseed: " + "1" * 400 + "\n")
    assert _read(tmp_path, "x: 9223372036854775807\n")["x"] == 2**63 - 1
    f = Fields({"x": 10**30, "y": 10**30}, "c.yaml")
    with pytest.raises(InputError, match=r"x: .* beyond a 64-bit integer"):
        f.number("x", integer=True)
    with pytest.raises(InputError, match=r"y: .* beyond"):
        f.number("y")


def test_numbers_beyond_the_magnitude_limit_are_refused(tmp_path):
    assert f"beyond ±{LIMITS.magnitude:g}" in _number_error(tmp_path, "1e300")
    assert "must be finite" in _number_error(tmp_path, "1e400")  # inf
    assert "must be finite" in _number_error(tmp_path, ".nan")
    f = Fields({"v": [0.0, 1e308, 0.0], "s": 1e30}, "c.yaml")
    with pytest.raises(InputError, match=r"v\[1\]: .*beyond"):
        f.vector("v")
    with pytest.raises(InputError, match=r"s: .*beyond"):
        f.number_or_vector("s")


# ------------------------------------------------------------------------- duplicate keys
def test_duplicate_keys_name_the_key_and_both_lines(tmp_path):
    """The last of two keys won silently (issue 11)."""
    first = r"line 3: refused: duplicate key 'seed' \(first at line 1\)"
    with pytest.raises(InputError, match=first):
        _read(tmp_path, "seed: 1\ndt: 0.1\nseed: 2\n")
    with pytest.raises(InputError, match=r"line 1: refused: duplicate key 'y'"):
        _read(tmp_path, "x: {y: 1, y: 2}\n")
    with pytest.raises(InputError, match="duplicate key 1"):
        _read(tmp_path, "1: a\n1: b\n")


def test_merge_keys_are_not_yaml_12(tmp_path):
    data = _read(tmp_path, "base: &b {a: 1}\nx:\n  <<: *b\n  c: 2\n")
    assert data["x"] == {"<<": {"a": 1}, "c": 2}  # an ordinary key: Fields.finish refuses it
    with pytest.raises(InputError, match=r"x\.<<: unknown key"):
        f = Fields(data, "c.yaml").section("x")
        f.number("c")
        f.finish()


# ------------------------------------------------------------------------- bombs
def test_alias_bomb_is_refused_fast_with_a_short_message(tmp_path):
    """A 482-byte alias bomb expanded to a 448 MB error line and 1.9 GB (issue 11)."""
    text = alias_bomb()
    assert len(text) < 600
    t0 = time.perf_counter()
    with pytest.raises(
        InputError, match="refused: the document, aliases expanded, exceeds"
    ) as info:
        _read(tmp_path, text)
    assert time.perf_counter() - t0 < 2.0
    assert len(str(info.value)) < 300


def test_aliases_within_the_limit_are_shared_values(tmp_path):
    data = _read(tmp_path, "m: &m {type: static}\no: [{motion: *m}, {motion: *m}]\n")
    assert data["o"][0]["motion"] == data["o"][1]["motion"] == {"type": "static"}


@pytest.mark.parametrize(
    ("text", "words"),
    [("a: &x [1, *x]\n", "refers to a list or mapping that holds it"),
     ("a: *nowhere\n", "is undefined")],
)  # fmt: skip
def test_recursive_and_undefined_aliases_are_refused(tmp_path, text, words):
    with pytest.raises(InputError, match=f"line 1: refused: alias .*{words}"):
        _read(tmp_path, text)


@pytest.mark.parametrize("depth", [LIMITS.yaml_depth + 1, 100, 5000, 100_000])
def test_deep_nesting_is_refused(tmp_path, depth):
    """``RecursionError`` on deep nesting (issue 11)."""
    with pytest.raises(InputError, match=r"line 1: .*nest"):
        _read(tmp_path, "a: " + "[" * depth + "]" * depth + "\n")
    inner = LIMITS.yaml_depth - 1  # the top-level mapping is one level
    assert _read(tmp_path, "a: " + "[" * inner + "]" * inner + "\n")["a"] is not None


def test_file_size_and_kind(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("x: " + "1" * (LIMITS.yaml_bytes + 1) + "\n")
    with pytest.raises(InputError, match="bytes exceed the limit"):
        read_yaml(big)
    with pytest.raises(InputError, match="not a regular file"):
        read_yaml(tmp_path)
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00x")
    with pytest.raises(InputError, match="line 1: byte 0xff at column 1 is not UTF-8 text"):
        read_yaml(tmp_path / "bin.yaml")
    with pytest.raises(InputError, match="top level: must be a mapping of keys, got list"):
        _read(tmp_path, "- 1\n")
    for empty in ("", "# only a comment\n\n", "~\n"):  # was "got NoneType"
        with pytest.raises(InputError, match="top level: is empty: a mapping of keys is needed"):
            _read(tmp_path, empty)


# ------------------------------------------------------------------------- messages
def test_echoed_values_are_short_whatever_the_input():
    assert len(shown("x" * 10**6)) <= 60
    assert len(shown(list(range(10**6)))) <= 60
    nested: list = []
    nested.append(nested)
    assert len(shown(nested)) <= 60
    assert shown(10**5000) == "an integer of about 5001 digits"
    assert shown("a\nb\x00\ud800") == r"'a\nb\x00\ud800'"


def test_error_lines_are_one_bounded_printable_line():
    error = InputError("bad\nvalue " + "y" * 10_000, file="f\n.yaml", field="k" * 1000 + "\x1b")
    text = str(error)
    assert "\n" not in text and "\x1b" not in text and text.isprintable()
    assert len(text) < 800
    assert error.reason.startswith("bad\nvalue")  # the unescaped reason stays available


def test_strings_must_be_printable(tmp_path):
    f = Fields({"name": "a\x01b", "text": "two\nlines\tok"}, "c.yaml")
    with pytest.raises(InputError, match=r"name: must be printable text, got 'a\\x01b'"):
        f.string("name")
    assert f.string("text", multiline=True) == "two\nlines\tok"


def test_unknown_keys_list_is_bounded():
    f = Fields({f"k{i}": i for i in range(10_000)}, "c.yaml")
    with pytest.raises(InputError, match=r"k0: unknown key \(also: .*, \.\.\.\)") as info:
        f.finish()
    assert len(str(info.value)) < 300
