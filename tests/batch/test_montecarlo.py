"""vcnav montecarlo and the executor: identical results on every backend, resume without
duplicates (also after kill -9 and a torn line), errors recorded, sweeps; compare and run
resume by the runs' inputs and clear what they own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from vcnav_perception import registry
from vcnav_perception._shared.resources import builtin_scenario
from vcnav_perception.batch.executor import Threads, run_tasks, thread_limits
from vcnav_perception.batch.generate import GeneratorConfig
from vcnav_perception.batch.montecarlo import EPISODES, parse_sweep, plan_runs, run_montecarlo
from vcnav_perception.batch.resume import JsonLines
from vcnav_perception.cli.commands import main
from vcnav_perception.planners.base import Planner

SMALL = GeneratorConfig(crowd=(1, 3), crossers=(0, 1), length_m=12.0)
FAST = {"planners": ["vcone", "wsg"], "perceptions": ["spheres"], "config": SMALL}


def _content(folder: Path) -> list[str]:
    """The lines without their timing field, sorted: what must not depend on the backend."""
    out = []
    for line in JsonLines(folder / EPISODES).read():
        line.pop("timing")
        out.append(json.dumps(line, sort_keys=True))
    return sorted(out)


def _keys(folder: Path) -> list[str]:
    return [line["key"] for line in JsonLines(folder / EPISODES).read()]


@pytest.mark.slow
def test_serial_pool_and_ray_give_identical_lines(tmp_path, capsys):
    """Ray runs for real: a local instance started (and stopped) by the command."""
    run_montecarlo(tmp_path / "serial", episodes=3, seed=4, **FAST)
    run_montecarlo(tmp_path / "pool", episodes=3, seed=4, workers=2, **FAST)
    code = main(["montecarlo", "--episodes", "3", "--seed", "4", "--planners", "vcone,wsg",
                 "--perception", "spheres", "--crowd", "1,3", "--crossers", "0,1", "--length",
                 "12", "--workers", "2", "--backend", "ray", "--out", str(tmp_path / "ray"),
                 "-q"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    serial = _content(tmp_path / "serial")
    assert len(serial) == 6 and all('"error":null' in line.replace(" ", "") for line in serial)
    assert _content(tmp_path / "pool") == serial
    assert _content(tmp_path / "ray") == serial


@pytest.mark.slow
def test_pool_workers_limit_their_threads():
    results = list(run_tasks(thread_limits, [0, 1], workers=2))  # the measured defaults
    assert all(error is None for _, _, error in results)
    assert all(r == {"blas": 1, "open3d": 1} for _, r, _ in results)
    assert Threads().for_workers(1) == Threads(1, 0) and Threads(2, 3).for_workers(4) == Threads(
        2, 3
    )
    before = thread_limits()
    ((_, inside, _),) = run_tasks(thread_limits, [0], workers=1, threads=Threads(blas=1, open3d=1))
    assert inside == {"blas": 1, "open3d": 1}
    assert thread_limits() == before  # the serial run restores this process's settings


def test_resume_never_duplicates_and_drops_torn_and_failed_lines(tmp_path):
    out = tmp_path / "mc"
    first = run_montecarlo(out, episodes=2, seed=1, **FAST)
    assert len(first) == 4 and len(set(_keys(out))) == 4
    timing = {line["key"]: line["timing"] for line in first}
    # a run that raised, a duplicate and a torn last line, as a crash could leave them
    lines = (out / EPISODES).read_text().splitlines(keepends=True)
    failed = json.loads(lines[0])
    failed.update(error="RuntimeError: x", key="f" * 24)
    (out / EPISODES).write_text(
        "".join(lines) + lines[1] + json.dumps(failed) + "\n" + lines[2][: len(lines[2]) // 2]
    )
    with pytest.raises(Exception, match="--resume"):
        run_montecarlo(out, episodes=3, seed=1, **FAST)  # a fresh run into a used folder
    again = run_montecarlo(out, episodes=3, seed=1, resume=True, **FAST)
    keys = _keys(out)
    assert len(keys) == len(set(keys)) == 6 == len(again)
    assert {line["episode"] for line in again} == {0, 1, 2}
    # the finished runs were not flown again (their timing is the first run's)
    assert all(line["timing"] == timing[line["key"]] for line in again if line["key"] in timing)
    assert (out / EPISODES).read_bytes().endswith(b"\n")
    # another seed, planner or generator is another run: refused with --resume
    for change in ({"seed": 2}, {"planners": ["vcone"]}):
        kwargs = {**FAST, "seed": 1, **change}
        with pytest.raises(Exception, match="differ"):
            run_montecarlo(out, episodes=3, resume=True, **kwargs)
    run_montecarlo(out, episodes=1, seed=2, overwrite=True, **FAST)
    assert len(_keys(out)) == 2


@pytest.mark.slow
def test_kill_9_loses_only_episodes_in_flight(tmp_path):
    out = tmp_path / "mc"
    argv = [sys.executable, "-m", "vcnav_perception.cli.commands", "montecarlo", "--episodes", "40",
            "--planners", "vcone,wsg", "--perception", "spheres", "--crowd", "1,3",
            "--crossers", "0,1", "--length", "12", "--seed", "3", "--out", str(out),
            "-q"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(_read(out)) < 4:
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _read(out)
    assert len(before) >= 4
    code = subprocess.run([*argv, "--resume", "--episodes", "6"], capture_output=True).returncode
    assert code == 0
    after = _keys(out)
    assert len(after) == len(set(after)) == max(12, len(before))
    assert set(line["key"] for line in before) <= set(after)


def _read(out: Path) -> list[dict]:
    try:
        return JsonLines(out / EPISODES).read()
    except OSError:
        return []


class _Boom(Planner):
    name = "boom"
    uses_scan = False
    uses_spheres = True

    def reset(self) -> None:
        pass

    def command(self, observation):
        raise ZeroDivisionError(f"boom at t = {observation.time:.1f}")


@pytest.fixture
def boom():
    registry.planners.register("boom", lambda scenario: _Boom())
    yield
    registry.planners.unregister("boom")


def test_a_run_that_raises_is_recorded_and_the_run_goes_on(tmp_path, boom):
    lines = run_montecarlo(
        tmp_path, episodes=2, planners=["boom", "wsg"], perceptions=["spheres"], config=SMALL
    )
    boom_lines = [line for line in lines if line["planner"] == "boom"]
    assert len(boom_lines) == 2
    assert all("ZeroDivisionError: boom" in line["error"] for line in boom_lines)
    assert all(
        line["error"] is None and line["outcome"] for line in lines if line["planner"] == "wsg"
    )
    assert "| boom | spheres | default | 0 | 2 |" in (tmp_path / "report.md").read_text()


def test_sweeps_give_each_planner_its_own_variants():
    sweeps = [parse_sweep("clearance=0.25,0.5"), parse_sweep("wsg.margin=0,0.25")]
    plan = plan_runs(["vcone", "wsg", "yab"], ["rays", "spheres"], sweeps, 0, SMALL)
    names = [(s.planner, s.perception, s.variant.name) for s in plan.specs]
    assert names == [
        ("vcone", "rays", "clearance=0.25"), ("vcone", "rays", "clearance=0.5"),
        ("vcone", "spheres", "clearance=0.25"), ("vcone", "spheres", "clearance=0.5"),
        ("wsg", None, "wsg.margin=0.0"), ("wsg", None, "wsg.margin=0.25"),
        ("yab", None, "default"),
    ]  # fmt: skip
    assert parse_sweep("half_angles=5:10,10:20")[1] == ((5.0, 10.0), (10.0, 20.0))
    for bad in ("clearance", "clearance=-1", "wsg.nothing=1", "nothing=1", "wsg.margin=a"):
        with pytest.raises(Exception, match="--sweep"):
            parse_sweep(bad)


def test_prediction_sweep_flies_each_prediction_and_checks_it_per_backend(tmp_path):
    sweeps = [parse_sweep("prediction=none,oracle")]
    plan = plan_runs(["vcone", "wsg"], ["spheres"], sweeps, 0, SMALL)
    names = [(s.planner, s.perception, s.variant.name) for s in plan.specs]
    assert names == [
        ("vcone", "spheres", "prediction=none"), ("vcone", "spheres", "prediction=oracle"),
        ("wsg", None, "default"),
    ]  # fmt: skip
    with pytest.raises(Exception, match="tracked needs a camera backend"):
        plan_runs(["vcone"], ["spheres"], [parse_sweep("prediction=tracked")], 0, SMALL)
    with pytest.raises(Exception, match="--sweep"):
        parse_sweep("prediction=psychic")
    lines = run_montecarlo(
        tmp_path, episodes=1, seed=2, planners=["vcone"], perceptions=["spheres"],
        sweeps=sweeps, config=SMALL, report=False,
    )  # fmt: skip
    assert [(line["variant_name"], line["prediction"]) for line in lines] == [
        ("prediction=none", "none"), ("prediction=oracle", "oracle"),
    ]  # fmt: skip


def test_cli_montecarlo_writes_report_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "mc"
    argv = ["montecarlo", "--episodes", "2", "--planners", "vcone-modified,yab", "--perception",
            "spheres", "--crowd", "2", "--crossers", "1", "--length", "12", "--out", str(out),
            "--sweep", "yab.margin=0,0.25", "-q"]  # fmt: skip
    code = main(argv)
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert "success [95 % CI]" in stdout and "McNemar" in stdout
    assert len(_keys(out)) == 2 * 3
    for name in ("report.md", "stats.json", "success_by_knob.png", "min_clearance.png"):
        assert (out / name).stat().st_size > 200
    run = json.loads((out / "run.json").read_text())
    assert run["sweeps"] == {"yab.margin": [0.0, 0.25]} and "report.md" in run["files"]
    for extra, field in (
        ([], "--resume"),  # used folder
        (["--resume", "--seed", "9"], "differ"),
        (["--planners", "nope", "--overwrite"], "--planners"),
        (["--sweep", "x=1", "--overwrite"], "--sweep"),
        (["--workers", "0", "--overwrite"], "--workers"),
        (["--address", "1.2.3.4:1", "--overwrite"], "--address"),
    ):
        code = main([*argv, *extra])
        err = capsys.readouterr().err
        assert code == 2 and field in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("flag", ["--resume", None])
def test_montecarlo_refuses_another_commands_folder_and_leaves_it_as_it_was(tmp_path, capsys, flag):
    """A folder without ``run.json`` that holds another command's output (here ``vcnav
    accuracy``'s, written before folders carried a marker) is not taken for a run: neither
    ``--resume`` nor a fresh run writes over its ``report.md``; one line naming the command
    that made it, exit 2, before any flight."""
    out = tmp_path / "acc"
    out.mkdir()
    (out / "report.md").write_text("# Perception accuracy: mine\n")
    (out / "accuracy.csv").write_text("source,frame\nmine,0\n")
    argv = ["montecarlo", "--episodes", "1", "--planners", "wsg", "--perception", "spheres",
            "--out", str(out), "-q", *([flag] if flag else [])]  # fmt: skip
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"{out}: was made by vcnav accuracy (it holds accuracy.csv)" in err
    assert "choose another --out, or --overwrite to replace it" in err
    assert sorted(p.name for p in out.iterdir()) == ["accuracy.csv", "report.md"]
    assert (out / "report.md").read_text() == "# Perception accuracy: mine\n"


def test_montecarlo_overwrite_takes_over_another_commands_folder_and_says_so(
    tmp_path, capsys, caplog
):
    """``--overwrite`` replaces: the run writes its own report over the other command's, says
    on stderr that the other command's files it does not write stay, and marks the folder."""
    out = tmp_path / "acc"
    out.mkdir()
    (out / "report.md").write_text("# Perception accuracy: mine\n")
    (out / "accuracy.csv").write_text("source,frame\nmine,0\n")
    argv = ["montecarlo", "--episodes", "1", "--planners", "wsg", "--perception", "spheres",
            "--out", str(out), "-q", "--overwrite"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    said = caplog.text  # the vcnav logger: "vcnav: ..." on stderr
    assert f"{out}: was made by vcnav accuracy; --overwrite takes it over" in said, said
    assert (out / "report.md").read_text() != "# Perception accuracy: mine\n"
    assert (out / "accuracy.csv").read_text() == "source,frame\nmine,0\n"  # not ours: kept
    assert json.loads((out / ".vcnav-made-by.json").read_text()) == {"command": "montecarlo"}


def test_montecarlo_resume_into_an_empty_folder_starts_the_run(tmp_path, capsys):
    out = tmp_path / "mc"
    out.mkdir()
    code = main(["montecarlo", "--episodes", "1", "--planners", "wsg", "--perception",
                 "spheres", "--crowd", "1", "--crossers", "0", "--length", "8", "--out",
                 str(out), "-q", "--resume"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert len(_keys(out)) == 1 and (out / "run.json").is_file()


# ----------------------------------------------------------------------------- compare / run
def _compare(capsys, out, *scenarios, extra=()):
    code = main(["compare", *scenarios, "--planners", "vcone,wsg", "--perception", "spheres",
                 "--no-run-plots", "--out", str(out), "-q", *extra])  # fmt: skip
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_compare_resumes_by_inputs_not_names(tmp_path, capsys, monkeypatch):
    scenario = yaml.safe_load(builtin_scenario("fig08_single").read_text())
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(scenario))
    out = tmp_path / "cmp"
    assert _compare(capsys, out, str(path))[0] == 0
    summary = json.loads((out / "fig08-single" / "vcone" / "summary.json").read_text())

    import vcnav_perception.batch.compare as compare

    flown = []
    real = compare.simulate
    monkeypatch.setattr(compare, "simulate", lambda *a, **k: flown.append(a[1]) or real(*a, **k))
    code, stdout, err = _compare(capsys, out, str(path), extra=["--resume"])
    assert code == 0, err
    assert flown == [] and "fig08-single" in stdout  # nothing flown again, same table
    # the same name, another obstacle speed: new inputs, flown again
    scenario["obstacles"][0]["motion"] = {"type": "constant_velocity", "velocity": [0, 0.1, 0]}
    path.write_text(yaml.safe_dump(scenario))
    assert _compare(capsys, out, str(path), extra=["--resume"])[0] == 0
    assert flown == ["vcone", "wsg"]
    assert json.loads((out / "fig08-single" / "vcone" / "summary.json").read_text()) != summary


@pytest.mark.slow
def test_fresh_compare_clears_what_it_owns_only(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert _compare(capsys, out, "fig08_single", "fig09_moving")[0] == 0
    mine = out / "notes.txt"
    mine.write_text("the user's own file")
    assert _compare(capsys, out, "fig08_single")[0] == 0
    assert not (out / "fig09-moving").exists() and not (out / "fig09-moving_top_view.png").exists()
    assert mine.read_text() == "the user's own file"
    rows = (out / "comparison.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 and all("fig08-single" in r for r in rows[1:])
    legacy = tmp_path / "legacy"
    (legacy / "a").mkdir(parents=True)
    (legacy / "comparison.csv").write_text("scenario\n")
    code, _, err = _compare(capsys, legacy, "fig08_single")
    assert code == 2 and "runs.jsonl" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_compare_on_workers_matches_serial(tmp_path, capsys):
    for name, extra in (("serial", []), ("pool", ["--workers", "2"])):
        assert (
            _compare(capsys, tmp_path / name, "fig08_single", "fig10_crowd_a", extra=extra)[0] == 0
        )

    def table(name):
        lines = (tmp_path / name / "comparison.csv").read_text().splitlines()
        return [line.rsplit(",", 1)[0] for line in lines]  # the step-time column aside

    assert table("pool") == table("serial") and len(table("serial")) == 5
    # the comparison figures, drawn by the workers too, are all there
    figures = sorted(p.name for p in (tmp_path / "serial").glob("*_*.png"))
    assert len(figures) == 4
    for name in figures:
        assert (tmp_path / "pool" / name).stat().st_size > 1000


@pytest.mark.slow
def test_run_resume_skips_finished_jobs(tmp_path, capsys, monkeypatch):
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(yaml.safe_dump({
        "name": "tiny", "out": str(tmp_path / "out"),
        "jobs": [
            {"compare": {"scenarios": ["fig08_single"], "planners": ["wsg", "yab"],
                         "run_plots": False}},
            {"simulate": {"scenario": "fig08_single", "planner": "wsg"}},
        ],
    }))  # fmt: skip
    assert main(["run", str(pipeline), "-q"]) == 0
    import vcnav_perception.batch.compare as compare

    flown = []
    real = compare.simulate
    monkeypatch.setattr(compare, "simulate", lambda *a, **k: flown.append(a[1]) or real(*a, **k))
    assert main(["run", str(pipeline), "-q", "--resume"]) == 0
    assert flown == []
    assert main(["run", str(pipeline), "-q"]) == 0  # fresh: everything again
    assert sorted(flown) == ["wsg", "wsg", "yab"]
    capsys.readouterr()


def test_progress_off_a_terminal_prints_rate_and_eta(capsys):
    from vcnav_perception._shared.progress import Progress

    bar = Progress(3, "montecarlo", mode="lines", unit="episode", every=0.0)
    for _ in range(3):
        bar.update()
    bar.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 4 and lines[-2].startswith("montecarlo: 3/3 episodes")
    assert all("episodes/s" in line and "ETA" in line for line in lines[:-1])
    assert lines[-1].startswith("montecarlo: 3 episodes in ")


def test_one_job_per_folder(tmp_path):
    from vcnav_perception._shared.errors import InputError
    from vcnav_perception.batch.resume import folder_lock

    held = folder_lock(tmp_path)  # another job holds the folder
    with held, pytest.raises(InputError, match="another vcnav job"):
        run_montecarlo(tmp_path, episodes=1, **FAST)
    assert [p.name for p in tmp_path.iterdir()] == []  # no lock file left behind


def test_an_interrupted_first_run_is_not_taken_for_an_old_folder(tmp_path, capsys, monkeypatch):
    """Killed after its first run's files but before its ledger line: the folder has a
    summary and an empty runs.jsonl; the next run goes ahead (and --resume flies it again)."""
    import vcnav_perception.batch.resume as resume

    out = tmp_path / "cmp"

    def killed(self, key, files, **fields):
        raise KeyboardInterrupt

    monkeypatch.setattr(resume.Ledger, "record", killed)
    assert _compare(capsys, out, "fig08_single")[0] == 130
    assert (out / "runs.jsonl").read_text() == "" and list(out.rglob("summary.json"))
    monkeypatch.undo()
    code, _, err = _compare(capsys, out, "fig08_single", extra=["--resume"])
    assert code == 0, err
    assert len(JsonLines(out / "runs.jsonl").read()) >= 2


@pytest.mark.parametrize(
    "edit",
    [
        {"collided": "yes"},  # a boolean that is a string
        {"min_clearance_m": float("nan")},  # a clearance that is no number
        {"episode": 7},  # an episode index its key does not belong to
        {"outcome": "won"},
    ],
    ids=["string bool", "nan clearance", "foreign episode", "unknown outcome"],
)
def test_resume_flies_again_what_an_edited_line_misstates(tmp_path, edit, quiet_logs):
    """A finished line edited by hand is not taken as this run's result on --resume: it is
    dropped and its run flown again, so the folder ends as an uninterrupted run's."""
    run_montecarlo(tmp_path / "clean", episodes=2, seed=3, **FAST)
    run_montecarlo(tmp_path / "edited", episodes=2, seed=3, **FAST)
    path = tmp_path / "edited" / EPISODES
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    lines[1].update(edit)
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    run_montecarlo(tmp_path / "edited", episodes=2, seed=3, resume=True, **FAST)
    assert _content(tmp_path / "edited") == _content(tmp_path / "clean")
