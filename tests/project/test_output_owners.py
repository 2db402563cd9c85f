"""One rule for every command's output folder: it records which command made it
(``.vcnav-made-by.json``), and a command refuses a folder another command made, before any
work (exit 2, one line naming the folder and that command); ``--overwrite``, where a command
has it, takes the folder over; the same command into its own folder behaves as before."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli

from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.files import MADE_BY, OUTPUT_SIGNATURES, OutputFolder

INTRINSICS = "60,60,39.5,29.5"

#: Every command that writes into a folder it is given (``simulate --record``: the recording).
COMMANDS = (
    "demo", "simulate", "simulate --record", "compare", "run", "sequence", "accuracy",
    "generate", "montecarlo",
)  # fmt: skip

#: The commands that have ``--overwrite``.
OVERWRITES = ("sequence", "montecarlo")


def _sequence(folder: Path) -> Path:
    """Three 80x60 ``.npy`` depth frames (metres), a pole ahead in the middle one."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(3):
        depth = np.full((60, 80), np.inf, dtype=np.float32)
        if i == 1:
            depth[:, 33:47] = 2.5
        np.save(folder / f"{i:03d}.npy", depth)
    return folder


def _argv(command: str, out: Path, tmp_path: Path) -> list[str]:
    """``vcnav COMMAND`` writing into ``out``, on the smallest inputs it takes."""
    if command == "demo":
        return ["demo", "--out", str(out), "-q"]
    if command == "simulate":
        return ["simulate", "fig08_single", "--planner", "wsg", "--perception", "spheres",
                "--duration", "0.2", "--no-plots", "-q", "--out", str(out)]  # fmt: skip
    if command == "simulate --record":
        flight = str(tmp_path / "flight")
        return ["simulate", "fig08_single", "--perception", "depth", "--duration", "0.2",
                "--no-plots", "-q", "--out", flight, "--record", str(out)]  # fmt: skip
    if command == "compare":
        return ["compare", "fig08_single", "--planners", "wsg", "--perception", "spheres",
                "--no-run-plots", "-q", "--out", str(out)]  # fmt: skip
    if command == "run":
        pipeline = tmp_path / "p.yaml"
        pipeline.write_text(
            "name: p\njobs:\n  - simulate: {scenario: fig08_single, planner: wsg, "
            "perception: spheres, out: s}\n"
        )
        return ["run", str(pipeline), "--no-plots", "-q", "--out", str(out)]
    if command == "sequence":
        seq = _sequence(tmp_path / "seq")
        return ["sequence", str(seq), "--format", "dir", "--intrinsics", INTRINSICS,
                "--no-plots", "-q", "--out", str(out)]  # fmt: skip
    if command == "accuracy":
        return ["accuracy", "fig08_single", "--sensor", "none", "--filter", "none",
                "--every", "50", "-q", "--out", str(out)]  # fmt: skip
    if command == "generate":
        return ["generate", "--out", str(out), "--count", "1"]
    assert command == "montecarlo"
    return ["montecarlo", "--episodes", "1", "--planners", "wsg", "--perception", "spheres",
            "-q", "--out", str(out)]  # fmt: skip


def _contents(folder: Path) -> dict[str, bytes | None]:
    """Every path below ``folder`` and the bytes of each file (``None``: a folder)."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else None
        for p in sorted(folder.rglob("*"))
    }


def _made_by(folder: Path) -> str:
    return json.loads((folder / MADE_BY).read_text(encoding="utf-8"))["command"]


PAIRS = [(maker, writer) for maker in COMMANDS for writer in COMMANDS if maker != writer]


@pytest.mark.parametrize(("maker", "writer"), PAIRS)
def test_a_command_refuses_a_folder_another_command_made(tmp_path, capsys, maker, writer):
    """Every pair: the folder (a marker and a result file) is left byte for byte as it was,
    one line names the folder, the command that made it and what to do, exit 2."""
    out = tmp_path / "theirs"
    OutputFolder(out).claim(maker)
    (out / "result.txt").write_text("a result of vcnav " + maker)
    before = _contents(out)
    code, _, err = run_cli(capsys, *_argv(writer, out, tmp_path))
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"{out}: was made by vcnav {maker} (its {MADE_BY} says so)" in err, err
    assert f"vcnav {writer} writes only into a new folder or one it made itself" in err, err
    assert ("--overwrite to replace it" in err) == (writer in OVERWRITES), err
    assert _contents(out) == before


@pytest.mark.parametrize(("commands", "name"), [(c, n) for c, names in OUTPUT_SIGNATURES
                                                for n in names])  # fmt: skip
def test_a_folder_written_before_markers_is_recognised_by_its_files(tmp_path, capsys, commands,
                                                                    name):  # fmt: skip
    """A folder without a marker that holds a file only one command writes is that
    command's: refused by another (here ``generate``, which writes none of them)."""
    out = tmp_path / "old"
    out.mkdir()
    (out / name).write_text("x")
    code, _, err = run_cli(capsys, *_argv("generate", out, tmp_path))
    made = " / ".join(f"vcnav {c}" for c in commands)
    assert code == 2 and f"{out}: was made by {made} (it holds {name})" in err, err
    assert sorted(p.name for p in out.iterdir()) == [name]


def _cheap(command: str) -> object:
    slow = ("accuracy", "compare", "montecarlo")
    return pytest.param(command, marks=pytest.mark.slow) if command in slow else command


@pytest.mark.parametrize("command", [_cheap(c) for c in COMMANDS if c != "demo"])
def test_every_command_marks_its_folder_and_is_refused_by_the_others_after(tmp_path, capsys,
                                                                          command):  # fmt: skip
    """A real run marks its folder; then ``generate`` (the cheapest writer, or ``simulate``
    into a folder ``generate`` made) is refused there, naming the command."""
    out = tmp_path / "mine"
    code, _, err = run_cli(capsys, *_argv(command, out, tmp_path))
    assert code == 0, err
    assert _made_by(out) == command
    other = "simulate" if command == "generate" else "generate"
    before = _contents(out)
    code, _, err = run_cli(capsys, *_argv(other, out, tmp_path))
    assert code == 2 and f"{out}: was made by vcnav {command}" in err, err
    assert _contents(out) == before


def test_demo_marks_its_folder_before_any_flight(tmp_path, capsys, monkeypatch):
    """``vcnav demo`` (too slow to fly here): the folder is marked before the flights start."""
    seen = []

    def flights(out, **_kwargs):
        seen.append(_made_by(out))
        return []

    monkeypatch.setattr("vcnav_perception.cli.demo.run_demo", flights)
    code, _, err = run_cli(capsys, *_argv("demo", tmp_path / "d", tmp_path))
    assert code == 0 and seen == ["demo"], err


def test_the_same_command_into_its_own_folder_behaves_as_before(tmp_path, capsys):
    """``simulate`` twice replaces its files; ``sequence`` twice asks for ``--resume`` or
    ``--overwrite`` (its own rule), and both work; the marker stays."""
    out = tmp_path / "s"
    for _ in range(2):
        code, _, err = run_cli(capsys, *_argv("simulate", out, tmp_path))
        assert code == 0 and _made_by(out) == "simulate", err
    seq = tmp_path / "q"
    argv = _argv("sequence", seq, tmp_path)
    assert run_cli(capsys, *argv)[0] == 0
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and "holds an earlier run: --resume continues it" in err, err
    for flag in ("--resume", "--overwrite"):
        code, _, err = run_cli(capsys, *argv, flag)
        assert code == 0 and _made_by(seq) == "sequence", err


def test_overwrite_takes_another_commands_folder_over(tmp_path, capsys, caplog):
    """``vcnav sequence --overwrite`` into a folder ``simulate`` made: the run goes ahead,
    says so, and the folder is the sequence run's from then on."""
    out = tmp_path / "flight"
    assert run_cli(capsys, *_argv("simulate", out, tmp_path))[0] == 0
    code, _, err = run_cli(capsys, *_argv("sequence", out, tmp_path), "--overwrite")
    assert code == 0, err
    assert f"{out}: was made by vcnav simulate; --overwrite takes it over" in caplog.text
    assert _made_by(out) == "sequence" and (out / "frames.csv").is_file()


@pytest.mark.parametrize("marker", ["not json", '{"files": []}', '{"command": 3}', "link"])
def test_a_marker_vcnav_did_not_write_is_refused_naming_it(tmp_path, marker):
    out = tmp_path / "o"
    out.mkdir()
    if marker == "link":
        (tmp_path / "elsewhere.json").write_text('{"command": "simulate"}')
        os.symlink(tmp_path / "elsewhere.json", out / MADE_BY)
    else:
        (out / MADE_BY).write_text(marker)
    with pytest.raises(InputError, match=f"{MADE_BY}: is not") as caught:
        OutputFolder(out).claim("simulate")
    assert "remove it or choose another --out" in str(caught.value)
