"""The ``vcnav`` command line: files written, exit code 2 with one line for bad input."""

from __future__ import annotations

import csv
import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from helpers import changed, write_yaml
from paths import REPO_ROOT

from vcnav_perception._shared.files import MADE_BY
from vcnav_perception._shared.resources import builtin_scenario
from vcnav_perception.cli.commands import main

GOOD = yaml.safe_load(builtin_scenario("fig08_single").read_text())


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_summary_trajectory_and_plots(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run(
        capsys, "simulate", "fig08_single", "--perception", "spheres", "--out", str(out_dir), "-q"
    )
    assert code == 0, err
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["scenario"] == "fig08-single"
    assert summary["outcome"] == "reached" and summary["min_clearance_m"] > 0
    header = (out_dir / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["step", "t", "x", "y", "z"]
    with (out_dir / "trajectory.csv").open() as fh:
        nearest = {row["nearest_obstacle"] for row in csv.DictReader(fh)}
    assert nearest == {GOOD["obstacles"][0]["name"]}  # by name, not index
    for png in ("top_view.png", "side_view.png", "clearance.png"):
        assert (out_dir / png).stat().st_size > 1000
    assert "fig08-single" in out


def test_cone_overrides_reach_the_run(tmp_path, capsys):
    out_dir = tmp_path / "run"
    args = [
        "simulate",
        str(builtin_scenario("fig08_single")),
        "--perception",
        "spheres",
        "--no-plots",
        "-q",
    ]
    args += [
        "--cone-height",
        "4",
        "--half-angles",
        "6,12",
        "--boundaries",
        "36",
        "--clearance",
        "0.3",
    ]
    code, _, err = run(capsys, *args, "--out", str(out_dir))
    assert code == 0, err
    s = json.loads((out_dir / "summary.json").read_text())
    assert s["cones"] == {"height_m": 4.0, "half_angles_deg": [6.0, 12.0], "boundaries": 36}
    assert s["clearance_m"] == 0.3


def bad_cases():
    def change(path, value):
        return changed(GOOD, path, value)

    return [
        ("missing field", change(("uav", "start"), ...), "uav.start"),
        ("wrong field", change(("uav", "v_max"), "fast"), "uav.v_max"),
        ("unknown mesh", change(("obstacles", 0, "mesh"), "unicorn.obj"), "obstacles[0].mesh"),
        (
            "too fast",
            change(("obstacles", 0, "motion", "velocity"), [-0.9, 0, 0]),
            "obstacles[0].motion",
        ),
        ("v_avoid low", change(("uav", "v_avoid"), 0.3), "uav.v_avoid"),
        ("v_avoid high", change(("uav", "v_avoid"), 1.2), "uav.v_avoid"),
        ("zero heading", change(("uav", "heading"), [0, 0, 0]), "uav.heading"),
        ("goal in obstacle", change(("uav", "goal"), [18, 0.3, 5]), "uav.goal"),
    ]


@pytest.mark.parametrize(("label", "data", "field"), bad_cases(), ids=[c[0] for c in bad_cases()])
def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys, label, data, field):
    path = write_yaml(tmp_path, data)
    code, _, err = run(capsys, "simulate", str(path), "--out", str(tmp_path / "o"), "-q")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and field in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "no_such_scenario"], "no built-in scenario"),
        (["simulate", "fig08_single", "--half-angles", "5,x"], "--half-angles"),
        (["simulate", "fig08_single", "--half-angles", "20,10"], "--half-angles"),
        (["simulate", "fig08_single", "--boundaries", "2"], "--boundaries"),
        (["simulate", "fig08_single", "--clearance", "-1"], "--clearance"),
        (["simulate", "fig08_single", "--planner", "bogus"], "invalid choice"),
        (["simulate"], "required"),
        (["run", "missing_pipeline.yaml"], "no such pipeline file"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv, words):
    try:
        code = main([*argv, "-q"])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err
    assert "Traceback" not in err


def test_installed_entry_point_exits_2_without_traceback(tmp_path):
    exe = shutil.which("vcnav") or str(Path(sys.executable).parent / "vcnav")
    if not Path(exe).exists():
        pytest.skip("vcnav entry point not installed in this environment")
    path = write_yaml(tmp_path, {**GOOD, "dt": -1})
    proc = subprocess.run(
        [exe, "simulate", str(path), "-q"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "dt" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run(
        [exe, "simulate", "--planner", "nope", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1


def test_compare_writes_tables_and_overlay_figures(tmp_path, capsys):
    out_dir = tmp_path / "cmp"
    code, out, err = run(
        capsys, "compare", "fig08_single", "--planners", "vcone,wsg", "--perception", "spheres",
        "--no-run-plots", "--out", str(out_dir), "-q",
    )  # fmt: skip
    assert code == 0, err
    rows = (out_dir / "comparison.csv").read_text().splitlines()
    assert rows[0].startswith("scenario,planner,perception,outcome,collisions,min_clearance_m,")
    assert [r.split(",")[1] for r in rows[1:]] == ["vcone", "wsg"]
    assert (out_dir / "fig08-single_top_view.png").stat().st_size > 1000
    assert (out_dir / "fig08-single_clearance.png").stat().st_size > 1000
    assert not (out_dir / "fig08-single" / "vcone" / "top_view.png").exists()
    assert "wsg" in out
    code, _, err = run(capsys, "compare", "fig08_single", "--planners", "vcone,astar", "-q")
    assert code == 2 and "--planners" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["bench", "step", "--obstacles", "-3"], "--obstacles"),
        (["bench", "step", "--modes", "rays,foo"], "--modes"),
        (["simulate", "fig08_single", "--record-every", "0"], "--record-every"),
        (["simulate", "fig08_single", "--video", "out.avi"], "--video"),
        (["simulate", "fig08_single", "--record", "x", "--perception", "spheres"], "--record"),
    ],
)
def test_bad_flags_name_the_flag(capsys, tmp_path, argv, flag):
    code, _, err = run(
        capsys, *argv, "-q", *(["--out", str(tmp_path)] if argv[0] == "simulate" else [])
    )
    assert code == 2
    assert err.count("\n") == 1 and flag in err, err


def test_written_files_are_readable_by_others(tmp_path, capsys):
    import os
    import stat

    out_dir = tmp_path / "run"
    mask = os.umask(0o022)
    try:
        code, _, _ = run(
            capsys,
            "simulate",
            "fig08_single",
            "--perception",
            "spheres",
            "--no-plots",
            "--out",
            str(out_dir),
            "-q",
        )
    finally:
        os.umask(mask)
    assert code == 0
    for name in ("summary.json", "trajectory.csv"):
        assert stat.S_IMODE((out_dir / name).stat().st_mode) == 0o644, name


def test_baseline_with_a_perception_says_it_is_not_used(capsys, tmp_path, caplog):
    code, _, _ = run(
        capsys,
        "simulate",
        "fig08_single",
        "--planner",
        "wsg",
        "--perception",
        "depth",
        "--no-plots",
        "--out",
        str(tmp_path),
        "-q",
    )
    assert code == 0
    assert "--perception depth is not used" in caplog.text


# --------------------------------------------------------------------------- sequences
SEQUENCE = REPO_ROOT / "data" / "sequences" / "fig08_single_depth"


def test_sequence_command_detects_writes_and_resumes(tmp_path, capsys):
    out = tmp_path / "replay"
    args = ["sequence", str(SEQUENCE), "--scenario", "fig08_single", "--out", str(out), "-q"]
    code, stdout, err = run(capsys, *args, "--limit", "5", "--video", "v.gif")  # inside --out
    assert code == 0, err
    assert "detected tum: 61 frames" in stdout and "zero = far (camera.yaml)" in stdout
    assert "5 frames: 5 destination" in stdout
    assert (out / "v.gif").stat().st_size > 1000 and f"v.gif to {out}" in stdout
    code, stdout, err = run(capsys, *args)
    assert code == 2 and "--resume continues it" in err and err.count("\n") == 1
    code, stdout, err = run(capsys, *args, "--resume", "--no-plots")
    assert code == 0, err
    assert "resuming after 5 finished frames" in stdout and "61 frames" in stdout
    rows = (out / "frames.csv").read_text().splitlines()
    assert len(rows) == 62 and rows[0].startswith("index,timestamp,file,valid_fraction,mode")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "tum" and summary["frames"] == 61 and summary["complete"]
    assert summary["config"]["planner"] == "vcone-modified"  # the scenario's


def test_bench_sequence_prints_reading_and_whole_runs(capsys):
    code, stdout, err = run(
        capsys, "bench", "sequence", str(SEQUENCE), "--scenario", "fig08_single",
        "--limit", "4", "--rounds", "1",
    )  # fmt: skip
    assert code == 0, err
    lines = [line for line in stdout.splitlines() if line.startswith("| ")]
    assert lines[1].startswith("| reading (cv2.imread of each file) | 4 |")
    assert lines[2].startswith("| vcnav sequence, rho = 0 m | 4 |")
    assert lines[3].startswith("| vcnav sequence, rho = 0.25 m | 4 |")


def test_pipeline_sequence_job(tmp_path, capsys):
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(
        yaml.safe_dump(
            {
                "name": "seq",
                "out": str(tmp_path / "out"),
                "jobs": [{"sequence": {"path": str(SEQUENCE), "scenario": "fig08_single",
                                       "limit": 3, "out": "replay", "plots": False}}],
            }
        )
    )  # fmt: skip
    code, _, err = run(capsys, "run", str(pipeline))
    assert code == 0, err
    assert len((tmp_path / "out" / "replay" / "frames.csv").read_text().splitlines()) == 4
    pipeline.write_text(pipeline.read_text().replace("limit: 3", "limit: -3"))
    code, _, err = run(capsys, "run", str(pipeline))
    assert code == 2 and "jobs[0].sequence.limit: must be >= 1" in err


_MATPLOTLIB_AFTER = (
    "import sys\n"
    "from vcnav_perception.cli.commands import main\n"
    "code = main(sys.argv[1:])\n"
    "print('matplotlib' in {m.split('.')[0] for m in sys.modules})\n"
    "sys.exit(code)\n"
)


@pytest.mark.slow
def test_run_no_plots_draws_nothing_and_imports_no_matplotlib(tmp_path):
    """``vcnav run --no-plots``: compare, simulate and sequence jobs write no PNG and the
    process never imports matplotlib (the same pipeline without the flag does both)."""
    scenario = write_yaml(tmp_path, {**GOOD, "duration": 1.0})
    jobs = [
        {"compare": {"scenarios": [str(scenario)], "planners": ["vcone"], "out": "cmp"}},
        {"simulate": {"scenario": str(scenario), "out": "sim"}},
        {"sequence": {"path": str(SEQUENCE), "limit": 2, "out": "seq"}},
    ]
    for flags, imported in ((["--no-plots"], "False"), ([], "True")):
        out = tmp_path / f"out{len(flags)}"
        pipeline = tmp_path / f"p{len(flags)}.yaml"
        pipeline.write_text(yaml.safe_dump({"name": "p", "out": str(out), "jobs": jobs}))
        done = subprocess.run(
            [sys.executable, "-c", _MATPLOTLIB_AFTER, "run", str(pipeline), "-q", *flags],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip().splitlines()[-1] == imported
        assert (out / "cmp" / "comparison.csv").is_file()
        assert (out / "seq" / "frames.csv").is_file()
        assert bool(list(out.rglob("*.png"))) == (not flags)


# ------------------------------------------------------------------------------ issue 11
SHORT = {**GOOD, "duration": 2.0}


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_name_that_is_a_path_is_refused_before_anything_is_written(tmp_path, capsys, monkeypatch):
    """``name: ../../../x`` made simulate (default folder) and compare write outside their
    folder (issue 11)."""
    work = tmp_path / "a" / "b" / "c"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    path = write_yaml(work, {**SHORT, "name": "../../../x"})
    for argv in (["simulate", str(path)], ["compare", str(path), "--planners", "wsg"]):
        code, _, err = run(capsys, *argv, "-q")
        assert code == 2
        assert "name: must be 1-64 letters" in _one_error_line(err)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b", "c", "scenario.yaml"]


@pytest.mark.parametrize("name", ["a\x01b", "tab\there", "\u202eevil"])
def test_control_characters_in_names_are_refused(tmp_path, capsys, name):
    """A lone surrogate or control characters in a name crashed matplotlib (issue 11)."""
    obstacle = {**GOOD["obstacles"][0], "name": name}
    for data in ({**SHORT, "name": name}, {**SHORT, "obstacles": [obstacle]}):
        code, _, err = run(
            capsys, "simulate", str(write_yaml(tmp_path, data)), "--out", str(tmp_path)
        )
        assert code == 2 and "name: must be" in _one_error_line(err)


def test_a_lone_surrogate_is_refused(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    text = yaml.safe_dump(SHORT).replace("name: o1", 'name: "\\ud800"')
    path.write_text(text)
    code, _, err = run(capsys, "simulate", str(path), "--out", str(tmp_path), "-q")
    assert code == 2 and str(path) in _one_error_line(err)
    from vcnav_perception._shared.errors import InputError
    from vcnav_perception.scenario import scenario_from_dict

    with pytest.raises(InputError, match="name: must be"):
        scenario_from_dict({**SHORT, "name": "x\ud800"})
    obstacle = {**GOOD["obstacles"][0], "name": "x\ud800"}
    with pytest.raises(InputError, match=r"obstacles\[0\]\.name: must be printable"):
        scenario_from_dict({**SHORT, "obstacles": [obstacle]})


def test_math_text_in_an_obstacle_name_is_drawn_as_text(tmp_path, capsys):
    obstacle = {**GOOD["obstacles"][0], "name": "$\\frac$"}
    path = write_yaml(tmp_path, {**SHORT, "obstacles": [obstacle]})
    code, _, err = run(
        capsys, "simulate", str(path), "--planner", "wsg", "--out", str(tmp_path / "o"), "-q"
    )
    assert code == 0, err
    assert (tmp_path / "o" / "top_view.png").stat().st_size > 1000


def test_a_scenario_without_obstacles_runs_and_plots(tmp_path, capsys):
    """No obstacles (allowed by README) crashed in plotting: "Axis limits cannot be NaN"."""
    path = write_yaml(tmp_path, {**SHORT, "obstacles": []})
    for planner in ("wsg", "vcone"):
        out_dir = tmp_path / planner
        code, _, err = run(
            capsys, "simulate", str(path), "--planner", planner, "--out", str(out_dir), "-q"
        )
        assert code == 0, err
        assert (out_dir / "clearance.png").stat().st_size > 1000
    code, _, err = run(
        capsys, "compare", str(path), "--planners", "wsg,vcone", "--out", str(tmp_path / "c"), "-q"
    )
    assert code == 0, err


def test_compare_refuses_two_scenarios_of_one_name(tmp_path, capsys):
    """The second overwrote the first's outputs (issue 11)."""
    first = write_yaml(tmp_path, SHORT)
    second = tmp_path / "other.yaml"
    second.write_text(yaml.safe_dump({**SHORT, "description": "another"}))
    code, _, err = run(
        capsys, "compare", str(first), str(second), "--out", str(tmp_path / "c"), "-q"
    )
    assert code == 2
    line = _one_error_line(err)
    assert "two scenarios are named 'fig08-single'" in line and str(second) in line
    assert not (tmp_path / "c").exists()


def _no_simulation(monkeypatch):
    import vcnav_perception.simulation as simulation

    def fail(*args, **kwargs):
        raise AssertionError("simulated before checking the output folder")

    monkeypatch.setattr(simulation, "simulate", fail)


@pytest.mark.parametrize("where", ["a file", "under a file", "name too long"])
def test_an_unwritable_out_is_exit_2_before_simulating(tmp_path, capsys, monkeypatch, where):
    """An unwritable --out was a traceback after the whole simulation (issue 11)."""
    (tmp_path / "taken").write_text("a file")
    out = {
        "a file": tmp_path / "taken",
        "under a file": tmp_path / "taken" / "run",
        "name too long": tmp_path / ("x" * 300),
    }[where]
    _no_simulation(monkeypatch)
    for command in (["simulate", "fig08_single"], ["compare", "fig08_single", "--planners", "wsg"]):
        code, _, err = run(capsys, *command, "--out", str(out), "-q")
        assert code == 2
        assert "--out: " in _one_error_line(err)
    # the video is a file inside --out (a relative path is relative to it): the same places
    # there are refused for it, naming --video (or --out, for a name too long as a whole)
    inside = tmp_path / "o"
    inside.mkdir()
    (inside / "taken").write_text("a file")
    name = {"a file": "taken/v.gif", "under a file": "taken/run/v.gif",
            "name too long": "x" * 300 + "/v.gif"}[where]  # fmt: skip
    video = ["--video", name, "--out", str(inside), "--perception", "depth"]
    code, _, err = run(capsys, "simulate", "fig08_single", *video, "-q")
    assert code == 2 and "--video: " in _one_error_line(err), err


def test_a_write_error_at_the_end_is_exit_2_with_the_path(tmp_path, capsys, monkeypatch):
    """A full disk was a traceback (issue 11)."""
    import errno

    from vcnav_perception._shared import files

    real = files.os.replace

    def full(src, dst):
        if str(dst).endswith("summary.json"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(files.os, "replace", full)
    out_dir = tmp_path / "run"
    code, _, err = run(
        capsys,
        "simulate",
        str(write_yaml(tmp_path, SHORT)),
        "--planner",
        "wsg",
        "--out",
        str(out_dir),
        "-q",
    )
    assert code == 2
    assert _one_error_line(err) == (
        f"vcnav: error: {out_dir / 'summary.json'}: cannot write (No space left on device)"
    )
    assert not any(p.name.endswith(".tmp") for p in out_dir.iterdir())


def test_record_never_writes_through_a_planted_link(tmp_path, capsys):
    """``--record`` followed a symlinked depth.txt (issue 11)."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    record = tmp_path / "seq"
    (record / "depth").mkdir(parents=True)
    for name in ("depth.txt", "groundtruth.txt", "camera.yaml"):
        (record / name).symlink_to(victim)
    path = write_yaml(tmp_path, {**GOOD, "duration": 0.3})
    code, _, err = run(
        capsys,
        "simulate",
        str(path),
        "--record",
        str(record),
        "--out",
        str(tmp_path / "o"),
        "-q",
        "--no-plots",
    )
    assert code == 0, err
    assert victim.read_text() == "keep me"
    assert not (record / "depth.txt").is_symlink()
    assert (record / "depth.txt").read_text().count(".png") == 3


def test_pipeline_jobs_stay_inside_the_pipeline_folder(tmp_path, capsys):
    """A job's ``out`` may not leave the pipeline's output folder (issue 11)."""
    for out, words in (("../elsewhere", "jobs[0].compare.out: must be a relative folder"),
                       ("/tmp/abs", "jobs[0].compare.out: must be a relative folder")):  # fmt: skip
        pipeline = tmp_path / "p.yaml"
        job = {"compare": {"scenarios": ["fig08_single"], "planners": ["wsg"], "out": out}}
        pipeline.write_text(
            yaml.safe_dump({"name": "p", "out": str(tmp_path / "o"), "jobs": [job]})
        )
        code, _, err = run(capsys, "run", str(pipeline), "-q")
        assert code == 2 and words in _one_error_line(err)
    job = {"compare": {"scenarios": ["fig08_single", "fig08_single"], "planners": ["wsg"]}}
    pipeline.write_text(yaml.safe_dump({"name": "p", "out": str(tmp_path / "o"), "jobs": [job]}))
    code, _, err = run(capsys, "run", str(pipeline), "-q")
    assert code == 2 and "jobs[0].compare.scenarios: two scenarios are named" in _one_error_line(
        err
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_concurrent_compares_into_one_folder_do_not_crash(tmp_path):
    """2 of 7 concurrent identical compares crashed with FileNotFoundError (issue 11)."""
    path = write_yaml(tmp_path, SHORT)
    argv = [
        sys.executable,
        "-m",
        "vcnav_perception.cli.commands",
        "compare",
        str(path),
        "--planners",
        "wsg",
        "-q",
        "--out",
        str(tmp_path / "same"),
    ]
    procs = [
        subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    results = [(p.communicate(timeout=300)[1], p.returncode) for p in procs]
    assert all(code == 0 for _, code in results), results
    hidden = [p.name for p in (tmp_path / "same").rglob("*") if p.name.startswith(".")]
    assert hidden == [MADE_BY]  # the folder's marker only: no temporary file left behind


def test_run_comparison_refuses_unsafe_names_built_in_python(tmp_path):
    from dataclasses import replace

    from vcnav_perception._shared.errors import InputError
    from vcnav_perception.batch.compare import run_comparison
    from vcnav_perception.scenario import load_scenario

    scenario = replace(load_scenario("fig08_single"), name="../escaped")
    with pytest.raises(InputError, match="scenarios: must be 1-64 letters"):
        run_comparison([scenario], ["wsg"], tmp_path / "c")
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "c").exists()


def test_every_pipeline_job_and_planner_parameter_is_checked_before_any_runs(tmp_path, capsys):
    """A bad planner parameter in a later job ran the first jobs, then failed naming the
    scenario (issue 11): now nothing runs and the error names the pipeline's field."""
    pipeline = tmp_path / "p.yaml"
    good = {"scenarios": ["fig08_single"], "planners": ["wsg"], "run_plots": False}
    jobs = [{"compare": good}, {"compare": {**good, "wsg": {"margin": -1}}}]
    pipeline.write_text(yaml.safe_dump({"name": "p", "out": str(tmp_path / "o"), "jobs": jobs}))
    code, _, err = run(capsys, "run", str(pipeline), "-q")
    assert code == 2
    assert (
        err.strip()
        == f"vcnav: error: {pipeline}: jobs[1].compare.wsg.margin: must be >= 0.0, got -1.0"
    )
    assert not (tmp_path / "o").exists()
    scenario = write_yaml(tmp_path, {**GOOD, "planner": {"yab": {"bearing_deg": 400}}})
    jobs = [{"compare": good}, {"simulate": {"scenario": str(scenario), "planner": "vcone"}}]
    pipeline.write_text(yaml.safe_dump({"name": "p", "out": str(tmp_path / "o"), "jobs": jobs}))
    code, _, err = run(capsys, "run", str(pipeline), "-q")
    assert code == 2 and "planner.yab.bearing_deg: must be <= 180.0" in err
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- explaining itself
def _parsers(parser, prefix=()):
    """Every (sub)parser of the command line with its command words."""
    import argparse

    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*prefix, name))


def test_help_lists_built_ins_and_an_example_per_subcommand(capsys):
    from vcnav_perception._shared.resources import builtin_names
    from vcnav_perception.cli.commands import EXAMPLES, _build_parser

    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for name in builtin_names("scenario") + builtin_names("pipeline"):
        assert name in out, name
    for example in EXAMPLES.values():
        assert example in out
    commands = {" ".join(words) for words, p in _parsers(_build_parser()) if words}
    leaves = commands - {"bench"}
    assert leaves == set(EXAMPLES)  # an example for every subcommand, and only for those
    for command in leaves:
        with pytest.raises(SystemExit):
            main([*command.split(), "--help"])
        text = capsys.readouterr().out
        assert f"example:\n  {EXAMPLES[command]}" in text, command
        words = shlex.split(EXAMPLES[command])
        assert words[0] == "vcnav" and " ".join(words[1:]).startswith(command)
        args = _build_parser().parse_args(words[1:])  # every example is a valid command line
        assert args.func is not None


def test_every_option_has_help_and_every_list_names_its_values():
    import argparse

    from vcnav_perception.bench.step import BENCH_MODES
    from vcnav_perception.cli.commands import _build_parser
    from vcnav_perception.registry import planners

    for words, parser in _parsers(_build_parser()):
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            if isinstance(action, argparse._SubParsersAction):
                continue
            where = f"vcnav {' '.join(words)} {'/'.join(action.option_strings) or action.dest}"
            assert action.help and action.help != argparse.SUPPRESS, where
            if action.choices:  # shown in the usage as {a,b}; the help must not hide them
                assert action.metavar is None, where
    # comma-separated lists name their values in the help (as --help shows it: %(default)s
    # is the option's default)
    parser = _build_parser()
    helps = {
        (tuple(words), opt): (action.help or "") % {**vars(action), "prog": p.prog}
        for words, p in _parsers(parser)
        for action in p._actions
        for opt in action.option_strings
    }
    modes = helps[(("bench", "step"), "--modes")]
    assert all(m in modes for m in BENCH_MODES)
    assert all(n in helps[(("compare",), "--planners")] for n in planners.names())
    assert "default 0" in helps[(("bench", "step"), "--seed")]


def test_list_prints_built_ins_with_their_descriptions(capsys):
    from vcnav_perception._shared.resources import builtin_names
    from vcnav_perception.registry import perceptions, planners

    code, out, err = run(capsys, "list")
    assert code == 0, err
    for name in builtin_names("scenario"):
        description = yaml.safe_load(builtin_scenario(name).read_text())["description"]
        assert any(name in line and description in line for line in out.splitlines()), name
    for registry in (planners, perceptions):
        for name in registry.names():
            assert f"{name}  " in out and registry[name].description in out
    assert "rock.obj" in out and "1280 faces, 1.7 x 2.0 x 1.3 m at scale 1" in out
    assert "ci_reduced" in out and "A reduced run of paper_figures.yaml for CI" in out
    code, out, _ = run(capsys, "list", "planners", "--json")
    listing = json.loads(out)
    assert list(listing) == ["planners"]
    assert [p["name"] for p in listing["planners"]] == list(planners.names())


def test_simulate_json_is_the_summary_and_the_files(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run(
        capsys, "simulate", "fig08_single", "--perception", "spheres", "--duration", "5",
        "--no-plots", "--out", str(out_dir), "--json", "-q",
    )  # fmt: skip
    assert code == 0, err
    data = json.loads(out)  # nothing else on stdout
    written = json.loads((out_dir / "summary.json").read_text())
    assert {k: v for k, v in written.items() if k not in ("events", "timing_ms")} == {
        k: v for k, v in data["summary"].items() if k != "timing_ms"
    }
    assert set(data["files"]) == {"trajectory", "summary"}
    assert all(Path(p).is_file() for p in data["files"].values())


def test_compare_json_is_every_summary(tmp_path, capsys):
    code, out, err = run(
        capsys, "compare", "fig08_single", "--planners", "vcone,yab", "--perception", "spheres",
        "--no-run-plots", "--out", str(tmp_path), "--json", "-q",
    )  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert [s["planner"] for s in data["summaries"]] == ["vcone", "yab"]
    with (tmp_path / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["outcome"] for r in rows] == [s["outcome"] for s in data["summaries"]]


def test_camera_flags_reach_the_depth_camera(tmp_path, capsys):
    from vcnav_perception.cli.commands import _build_parser
    from vcnav_perception.cli.options import _scenario
    from vcnav_perception.simulation import build_perception

    args = _build_parser().parse_args(
        ["simulate", "fig08_single", "--camera-mount", "level", "--noise-std", "0.02"]
    )
    scenario = _scenario(args.scenario, args)
    assert scenario.camera.mount == "level" and scenario.camera.noise_std == 0.02
    sense = build_perception(scenario, "depth")
    assert sense.mount == "level" and sense.noise_std == 0.02
    plain = _scenario("fig08_single", _build_parser().parse_args(["simulate", "fig08_single"]))
    assert plain.camera.mount == "forward" and plain.camera.noise_std == 0.0
    assert plain.camera.sensor is None and plain.camera.preprocess is None
    from vcnav_perception.camera.filters import parse_filter
    from vcnav_perception.camera.sensors import parse_sensor

    args = _build_parser().parse_args(
        ["simulate", "fig08_single", "--sensor", "d435+dropout:0.05", "--preprocess", "median"]
    )
    scenario = _scenario(args.scenario, args)
    camera = scenario.camera
    assert camera.sensor.config == parse_sensor("d435+dropout:0.05").config
    assert camera.preprocess == parse_filter("median")
    sense = build_perception(scenario, "depth")
    assert sense.sensor.config == camera.sensor.config and sense.preprocess is camera.preprocess
    for flag, value in (("--sensor", "d999"), ("--preprocess", "blur9"),
                        ("--sensor", "kinect_v1+resolution:333x222")):  # fmt: skip
        code, _, err = run(capsys, "simulate", "fig08_single", flag, value, "-q")
        assert code == 2 and err.count("\n") == 1 and flag in err, err
    code, _, err = run(capsys, "simulate", "fig08_single", "--noise-std", "-1", "-q")
    assert code == 2 and err.count("\n") == 1 and "--noise-std" in err
    with pytest.raises(SystemExit) as info:  # an argparse usage error
        main(["simulate", "fig08_single", "--camera-mount", "up", "-q"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "--camera-mount" in err and "'forward', 'level'" in err


def test_progress_lines_when_not_on_a_terminal(tmp_path, capsys, monkeypatch):
    from vcnav_perception._shared import progress

    monkeypatch.setattr(progress, "LINE_EVERY_S", 0.0)  # a line per step
    code, _, err = run(
        capsys, "simulate", "fig08_single", "--perception", "spheres", "--duration", "1",
        "--no-plots", "--out", str(tmp_path),
    )  # fmt: skip
    assert code == 0
    lines = [line for line in err.splitlines() if line.startswith("fig08-single [vcone-modified]")]
    assert len(lines) >= 10 and lines[0].startswith("fig08-single [vcone-modified]: 1/10 steps")
    assert "steps/s" in lines[0] and "ETA" in lines[0]
    code, _, err = run(
        capsys, "simulate", "fig08_single", "--perception", "spheres", "--duration", "1",
        "--no-plots", "--out", str(tmp_path), "-q",
    )  # fmt: skip
    assert code == 0 and "steps/s" not in err


def test_progress_modes():
    import io

    from vcnav_perception._shared.progress import Progress, progress_mode

    class Tty(io.StringIO):
        def isatty(self):
            return True

    assert progress_mode(True) is None
    assert progress_mode(False, Tty()) == "bar" and progress_mode(False, io.StringIO()) == "lines"
    stream = io.StringIO()
    with Progress(4, "job", mode="lines", unit="frame", every=0.0, stream=stream) as bar:
        for _ in range(4):
            bar.update()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("job: 1/4 frames,") and lines[-2].startswith("job: 4/4 frames,")
    assert lines[-1].startswith("job: 4 frames in ")  # the last line: how long it took
    silent = io.StringIO()
    with Progress(4, "job", mode=None, every=0.0, stream=silent) as bar:
        bar.update(4)
    assert silent.getvalue() == ""
    with pytest.raises(ValueError, match="progress"):
        Progress(1, "job", mode="loud")


def test_a_mesh_file_of_implausible_size_warns(tmp_path, caplog):
    import logging

    import trimesh

    from vcnav_perception.scenario import load_scenario

    trimesh.creation.box(extents=(63.0, 39.0, 29.0)).export(tmp_path / "pot.stl")  # millimetres?
    trimesh.creation.box(extents=(1.5, 1.0, 1.0)).export(tmp_path / "crate.stl")
    data = {**GOOD, "obstacles": [
        {"name": "pot", "mesh": "pot.stl", "position": [100, 0, 5]},
        {"name": "crate", "mesh": "crate.stl", "position": [12, 3, 5]},
        {"name": "wall", "mesh": "box", "scale": [1, 40, 10], "position": [60, 0, 5]},
    ]}  # fmt: skip
    path = write_yaml(tmp_path, data)
    with caplog.at_level(logging.WARNING, logger="vcnav"):
        load_scenario(path)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1, warnings  # not the metre-sized crate, not the primitive wall
    assert "obstacles[0].mesh: pot.stl is 63 m across at scale 1" in warnings[0]
    assert "0.001 or 0.01" in warnings[0] and str(path) in warnings[0]
    caplog.clear()
    data["obstacles"][0]["scale"] = 0.01  # centimetres
    with caplog.at_level(logging.WARNING, logger="vcnav"):
        load_scenario(write_yaml(tmp_path, data))
    assert not caplog.records


def test_simulate_writes_video_and_rerun_recording(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    pytest.importorskip("rerun")
    video, rrd = tmp_path / "o" / "v" / "run.mp4", tmp_path / "o" / "r" / "run.rrd"  # in --out
    code, out, err = run(
        capsys, "simulate", "fig08_single", "--duration", "2", "--record-every", "5",
        "--video", str(video), "--rerun", str(rrd), "--no-plots", "--out", str(tmp_path / "o"),
        "-q",
    )  # fmt: skip
    assert code == 0, err
    assert f"wrote 4 overlay frames to {video}" in out
    assert f"wrote a 3D recording of 5 steps to {rrd}" in out
    assert video.stat().st_size > 1000 and rrd.stat().st_size > 1000
    code, out, err = run(
        capsys, "sequence", str(builtin_scenario("fig08_single").parents[1] / "sequences" /
        "fig08_single_depth"), "--limit", "2", "--rerun", "s.rrd",
        "--no-plots", "--out", str(tmp_path / "s"), "-q",
    )  # fmt: skip
    assert code == 0, err
    assert (tmp_path / "s" / "s.rrd").stat().st_size > 1000 and "s.rrd" in out


def test_ctrl_c_says_where_the_finished_work_is_and_that_resume_continues(
    tmp_path, monkeypatch, capsys
):
    import vcnav_perception.cli.montecarlo as montecarlo_cli
    import vcnav_perception.cli.simulate as simulate_cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(montecarlo_cli, "_cmd_montecarlo", interrupted)
    monkeypatch.setattr(simulate_cli, "_cmd_simulate", interrupted)
    out = tmp_path / "mc"
    assert main(["montecarlo", "--episodes", "2", "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip() == (
        f"vcnav: interrupted; what finished is kept in {out}: the same command with "
        "--resume continues"
    )
    # a command without --resume says only that it was interrupted
    assert main(["simulate", "fig08_single", "--out", str(tmp_path / "s")]) == 130
    assert capsys.readouterr().err.strip() == "vcnav: interrupted"
