"""The generated result blocks (tools/readme.py) are in their homes and have not drifted, and the
Python examples that show values (once README.md's, now on the docs pages) give them."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import numpy as np
import pytest
from paths import REPO_ROOT

ROOT = REPO_ROOT
DOCS = ROOT / "docs"


def _example(page: Path, marker: str) -> str:
    """The first python block of ``page`` that contains ``marker``."""
    if not page.exists():
        pytest.skip(f"no {page.relative_to(ROOT)} next to the tests")
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)
    found = [b for b in blocks if marker in b]
    assert found, f"{page.relative_to(ROOT)} has no python example with {marker!r}"
    return found[0]


def _shown_values(code: str) -> list[tuple[str, object]]:
    """``(expression, value)`` of every line ``expression  # value`` of an example whose
    comment starts with a Python literal (up to a ``:`` that explains it)."""
    out = []
    for line in code.splitlines():
        expression, hash_, comment = line.partition("  # ")
        if not hash_ or "=" in expression.replace("==", ""):
            continue
        for text in (comment, comment.split(":")[0]):
            try:
                out.append((expression.strip(), ast.literal_eval(text.strip())))
                break
            except (SyntaxError, ValueError):
                continue
    return out


def _agrees(value, shown) -> bool:
    """``value`` is what the README shows: floats to the decimals shown, tuples elementwise."""
    if isinstance(shown, tuple):
        return len(value) == len(shown) and all(map(_agrees, value, shown))
    if isinstance(shown, float):
        decimals = len(repr(shown).partition(".")[2])
        return round(float(value), decimals) == shown
    return value == shown


def test_readme_python_example_runs(monkeypatch):
    """The one-block example of docs/guides/python-api.md (README's until the docs took it)."""
    page = DOCS / "guides" / "python-api.md"
    example = _example(page, "result = simulate(")
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(example, str(page), "exec"), namespace)
    assert namespace["result"].summary["outcome"] == "reached"
    assert namespace["scan"].free.shape == (4, 100)
    assert namespace["choice"].cone >= 0
    # every value shown in a comment is what the line gives
    shown = _shown_values(example)
    assert len(shown) >= 3, shown  # the outcome and clearance, the trajectory, the scan
    for expression, value in shown:
        got = eval(expression, namespace)
        assert _agrees(got, value), f"{page.name} shows {expression} as {value!r}, it gives {got!r}"
    page = DOCS / "guides" / "extending.md"
    stepping = _example(page, "while not sim.done")
    exec(compile(stepping, str(page), "exec"), namespace)
    assert namespace["sim"].done and namespace["sim"].result().summary["outcome"] == "reached"


# --------------------------------------------------------------------------- generated blocks
def test_shown_values_are_read_and_compared_to_their_precision():
    code = (
        "result.summary[\"outcome\"], x  # ('reached', 0.119)\n"
        "y.shape                       # (310, 3): steps + 1\n"
        "depth = f()                   # (480, 640) float32\n"
        "choice.cone                   # the innermost cone\n"
    )
    assert _shown_values(code) == [
        ('result.summary["outcome"], x', ("reached", 0.119)),
        ("y.shape", (310, 3)),
    ]
    assert _agrees(("reached", 0.1194), ("reached", 0.119))
    assert not _agrees(("reached", 0.1184), ("reached", 0.119))
    assert not _agrees((311, 3), (310, 3))


def test_drift_ignores_timings_but_not_results():
    from readme import drift

    old = (
        "| scenario | outcome | min clearance [m] | step median [ms] |\n|---|---|---|---|\n"
        "| a | reached | 0.046 | 2.38 |\n\n`vcnav demo` runs in 14 s here. Measured on X.\n"
    )
    faster = old.replace("2.38", "1.90").replace("14 s", "9 s").replace("on X", "on Y")
    assert drift(old, faster) == []
    assert drift(old, old.replace("reached", "collided"))  # an outcome
    assert drift(old, old.replace("0.046", "0.048"))  # a number beyond its printed precision
    assert drift(old, old + "| b | reached | 0.1 | 1.0 |\n")  # a row more


def test_drift_compares_numbers_to_their_printed_precision_and_counts_exactly():
    from readme import drift

    old = (
        "| planner | outcome | collisions | clearance [m] | effort [rad] |\n|---|---|---|---|---|\n"
        "| vcone | reached | 0 | −0.064 | 18.90 |\n\nRates 12/16, +7.5 % over oracle.\n"
    )
    # one unit of the last printed digit: what a last bit can move through rounding
    assert drift(old, old.replace("−0.064", "−0.065")) == []
    assert drift(old, old.replace("18.90", "18.89")) == []
    assert drift(old, old.replace("+7.5 %", "+7.6 %")) == []
    # more than that is a result that moved; counts and text never move
    assert drift(old, old.replace("−0.064", "−0.066"))
    assert drift(old, old.replace("18.90", "18.50"))
    assert drift(old, old.replace("−0.064", "0.064"))  # the sign of a clearance
    assert drift(old, old.replace("| 0 |", "| 1 |"))
    assert drift(old, old.replace("12/16", "13/16"))
    assert drift(old, old.replace("oracle", "none"))


def test_crossing_table_counts_outcomes_and_times_against_no_prediction():
    from readme import crossing_table

    def run(scenario, planner, prediction, outcome, clearance, t):
        return {
            "scenario": scenario, "planner": planner, "perception": "depth",
            "prediction": prediction, "outcome": outcome, "reached": outcome == "reached",
            "collided": outcome == "collided", "min_clearance_m": clearance,
            "time_to_goal_s": t,
        }  # fmt: skip

    none = [
        run("crossing-a", "vcone", "none", "collided", -0.1, 30.0),
        run("crossing-b", "vcone", "none", "reached", 0.5, 20.0),
        run("fig08-single", "vcone", "none", "reached", 0.2, 31.0),
    ]
    tracked = [
        run("crossing-a", "vcone", "tracked", "reached", 0.3, 33.0),
        run("crossing-b", "vcone", "tracked", "reached", 0.6, 21.0),
        run("fig08-single", "vcone", "tracked", "reached", 0.25, 31.0),
    ]
    oracle = [
        run("crossing-a", "vcone", "oracle", "reached", 0.2, 30.0),
        run("crossing-b", "vcone", "oracle", "collided", -0.1, None),
        run("fig08-single", "vcone", "oracle", "reached", 0.2, 31.0),
    ]
    table = crossing_table([("none", none), ("tracked", tracked), ("oracle", oracle)])
    rows = {line.split(" | ")[2]: line for line in table.splitlines() if "| vcone |" in line}
    assert "| 1/2 | −0.100 / 0.200 | 25.0 | - | - | 1/1 |" in rows["none"]
    # time against none: crossing-a +10 % and crossing-b +5 %, both reached in both runs;
    # against oracle: crossing-a +10 % (crossing-b's oracle run did not reach the goal)
    assert (
        "| 2/2 | 0.300 / 0.450 | 27.0 | +7.5 % / +10.0 % (2) | +10.0 % / +10.0 % (1) | 1/1 |"
        in rows["tracked"]
    )
    assert "| 1/2 | −0.100 / 0.050 | 30.0 | +0.0 % / +0.0 % (1) | - | 1/1 |" in rows["oracle"]
    assert "| fig08-single | R 0.200 | R 0.250 |" in table
    assert "Reached without collision by no planner: none." in table


def test_sequence_speed_block_says_whether_each_target_is_met():
    from readme import sequence_speed_text

    from vcnav_perception.bench.sequence import SequenceBenchRow

    def rows(rho0: float, rho25: float) -> list[SequenceBenchRow]:
        return [
            SequenceBenchRow("reading (cv2.imread of each file)", 305, 0.5, None),
            SequenceBenchRow("vcnav sequence, rho = 0 m", 305, 0.5 * rho0, rho0, 0.0),
            SequenceBenchRow("vcnav sequence, rho = 0.25 m", 305, 0.5 * rho25, rho25, 0.25),
        ]

    text = sequence_speed_text(
        [("The recording", rows(1.2, 1.6)), ("Real frames", rows(1.3, 1.4))], 5, (1.0, 2.0)
    )
    recording, real = text.split("Real frames:")
    assert "rho = 0 m within 1.25 x the reading: met (1.20)" in recording
    assert "rho = 0.25 m within 1.5 x the reading: not met (1.60)" in recording
    assert "| vcnav sequence, rho = 0 m | 305 | 0.600 | 508.3 | 1.20 (+20 %) |" in recording
    assert "rho = 0 m within 1.25 x the reading: not met (1.30)" in real
    assert "rho = 0.25 m within 1.5 x the reading: met (1.40)" in real
    assert "Load average 1.0 at the start, 2.0 at the end" in real and "Measured on" in real


def test_replay_table_compares_each_frame_with_the_flight_at_its_time():
    from readme import replay_table

    flight = [
        {"t": "0", "mode": "destination", "cone": "-1"},
        {"t": "0.1", "mode": "avoidance", "cone": "0"},
        {"t": "0.2", "mode": "avoidance", "cone": "1"},
    ]
    frames = [
        {"timestamp": "0.0", "mode": "destination", "cone": "-1"},
        {"timestamp": "0.1", "mode": "avoidance", "cone": "2"},  # same mode, other cone
        {"timestamp": "0.2", "mode": "invalid", "cone": "-1"},
        {"timestamp": "0.3", "mode": "destination", "cone": "-1"},  # no flight row
    ]
    table = replay_table([("x", frames)], flight)
    assert "| x | 4 | 2 | 1 | 0 | 1 | 2 | 1 |" in table
    assert "at t = 0.1 s." in table


def test_prediction_montecarlo_block_pairs_the_predictions(tmp_path, monkeypatch):
    import readme

    monkeypatch.setattr(
        readme, "PREDICTION_MONTECARLO_ARGS",
        "--episodes 2 --planners vcone --perception spheres --sweep prediction=none,oracle "
        "--crowd 1 --crossers 1 --length 12 --seed 1",
    )  # fmt: skip
    text = readme._montecarlo_prediction(tmp_path)
    assert "| vcone | spheres | prediction=none | 2 | 0 |" in text
    assert "| vcone | spheres | prediction=oracle | 2 | 0 |" in text
    lines = [json.loads(x) for x in (tmp_path / "montecarlo-prediction" / "episodes.jsonl")
             .read_text().splitlines()]  # fmt: skip
    ok = {(x["prediction"], x["episode"]): x["outcome"] == "reached" for x in lines}
    counts = [sum(ok[("none", e)] == a and ok[("oracle", e)] == b for e in (0, 1))
              for a, b in ((True, True), (True, False), (False, True), (False, False))]  # fmt: skip
    assert f"| vcone | none | oracle | 2 | {' | '.join(map(str, counts))} |" in text


@pytest.mark.slow
def test_clutter_montecarlo_block_flies_cluttered_episodes(tmp_path, monkeypatch):
    import readme

    monkeypatch.setattr(
        readme, "CLUTTER_MONTECARLO_ARGS",
        "--episodes 2 --planners vcone --perception spheres --sweep prediction=oracle "
        "--crowd 1 --crossers 1 --length 12 --clutter pillars --seed 1",
    )  # fmt: skip
    text = readme._montecarlo_clutter(tmp_path)
    assert "| vcone | spheres | prediction=oracle | 2 | 0 |" in text
    lines = [json.loads(x) for x in (tmp_path / "montecarlo-clutter" / "episodes.jsonl")
             .read_text().splitlines()]  # fmt: skip
    assert len(lines) == 2 and all(x["error"] is None for x in lines)


@pytest.mark.slow
def test_persist_sweep_block_has_a_cell_per_memory(tmp_path, monkeypatch):
    import readme

    monkeypatch.setattr(readme, "PERSIST_TIMES", (5.0, 8.0))
    monkeypatch.setattr(readme, "PERSIST_SCENARIOS", ("rear_left_v035",))
    text = readme._persist_sweep(tmp_path, workers=1)
    rows = [r for r in text.splitlines() if r.startswith("| rear_left_v035 |")]
    assert len(rows) == 2  # one per planner
    outcomes = ("reached", "collided", "trapped", "timeout")
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")][2:]
        assert len(cells) == 3  # oracle, 5 s, 8 s
        assert all(c.endswith(" s") or "%)" in c or c in outcomes for c in cells), row


def test_every_generated_block_is_in_its_home_and_nowhere_else():
    """Each block of tools/readme.py's table is in the one file its ``home`` names (README.md
    or a docs page), once; no file holds a block the table does not know."""
    from readme import BLOCKS, home, locate, shown, where

    if not (ROOT / "README.md").exists():
        pytest.skip("no README.md next to the tests")
    found = locate(ROOT)
    assert set(found) == set(BLOCKS), "\n".join(where(ROOT))
    for name in BLOCKS:
        assert found[name] == [home(name, ROOT)], "\n".join(where(ROOT))
        assert shown(name, ROOT).strip(), f"{name}: an empty generated block"
    assert any(b.home != "README.md" for b in BLOCKS.values())  # homes are read, not assumed


def test_blocks_are_updated_checked_and_moved_in_their_home(tmp_path, monkeypatch):
    """``update`` and ``check`` read and write a block where its home is, not README.md;
    ``move`` cuts a block from one file into a placeholder of another."""
    import readme

    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text(
        "# x\n\n<!-- generated: a (python tools/readme.py --update a) -->\nold a\n"
        "<!-- end: a -->\n\nafter\n"
    )
    page = tmp_path / "docs" / "p.md"
    page.write_text(
        "# p\n\n<!-- generated: b (python tools/readme.py --update b) -->\nold b\n"
        "<!-- end: b -->\n\ntext\n\n<!-- block: a -->\n\nclosing\n"
    )
    monkeypatch.setattr(readme, "BLOCKS", {
        "a": readme.Block("a", "echo a", lambda work, workers: "| n |\n|---|\n| 1 |\n"),
        "b": readme.Block("b", "echo b", lambda work, workers: "| n |\n|---|\n| 2 |\n",
                          home="docs/p.md"),
    })  # fmt: skip
    assert readme.check(["a", "b"], root=tmp_path) == {
        "a": ["line 1: README 'old a' != now 'n'", "README has 1 lines, regenerated 3"],
        "b": ["line 1: README 'old b' != now 'n'", "README has 1 lines, regenerated 3"],
    }
    readme.update(["b"], root=tmp_path)
    assert "| 2 |" in page.read_text() and "old a" in (tmp_path / "README.md").read_text()
    assert readme.check(["b"], root=tmp_path) == {"b": []}
    assert readme.where(tmp_path)[0].endswith("README.md")
    # a: from README.md into the page's placeholder
    source = readme.move("a", page, root=tmp_path)
    assert source == tmp_path / "README.md"
    assert "generated" not in source.read_text() and "after" in source.read_text()
    text = page.read_text()
    assert "<!-- block: a -->" not in text
    assert text.index("old a") < text.index("closing") and text.index("text") < text.index("old a")
    assert "docs/p.md" in readme.where(tmp_path)[0] and "<-" in readme.where(tmp_path)[0]


def test_cheap_readme_blocks_have_not_drifted():
    """Blocks that take a few seconds: regenerated on every test run."""
    from readme import check, shared_data

    names = ["sequence-replay"]
    if shared_data() is not None:  # the third-party frames, where they exist
        names.append("real-frames")
    assert check(names) == {name: [] for name in names}


@pytest.mark.slow
def test_sequence_accuracy_block_has_not_drifted():
    """``vcnav accuracy`` on slambook2 (twice) and the shipped recording: about 20 s."""
    from readme import check, shared_data

    if shared_data() is None:
        pytest.skip("no ../shared/data")
    assert check(["sequence-accuracy"]) == {"sequence-accuracy": []}


@pytest.mark.slow
@pytest.mark.parametrize("block", ["demo", "paper", "crossing-example"])
def test_readme_results_have_not_drifted(block):
    """The result tables are what the commands give today (regenerate with
    ``python tools/readme.py --update demo paper crossing-example``)."""
    from readme import check

    assert check([block]) == {block: []}


def test_readme_sequence_example_runs(monkeypatch):
    page = DOCS / "guides" / "recorded-sequences.md"
    example = _example(page, "iter_sequence(")
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(example, str(page), "exec"), namespace)
    frame = namespace["frame"]
    assert frame.depth.shape == (480, 640) and frame.index == 60 and frame.T_world_cam is not None


def _nudged(scenario, ulps: int):
    """``scenario`` with the UAV's start, heading and goal moved by ``ulps`` units in the
    last place of each coordinate (at least of 1.0): rounding of another CPU or BLAS."""
    import dataclasses

    def nudge(v):
        v = np.asarray(v, dtype=np.float64)
        return v + ulps * np.spacing(np.maximum(np.abs(v), 1.0))

    heading = nudge(scenario.uav.heading)
    uav = dataclasses.replace(
        scenario.uav,
        start=nudge(scenario.uav.start),
        heading=heading / np.linalg.norm(heading),
        goal=nudge(scenario.uav.goal),
    )
    return dataclasses.replace(scenario, uav=uav)


@pytest.mark.slow
@pytest.mark.parametrize("ulps", [-3, 4])
def test_demo_rows_do_not_hang_on_the_last_bit(tmp_path, ulps):
    """The demo's flights from starts, headings and goals a few ulps off give README's demo
    rows (to their printed precision): its figures are results, not rounding."""
    from readme import drift, shown

    from vcnav_perception._shared.resources import builtin_scenario
    from vcnav_perception.batch.compare import run_comparison
    from vcnav_perception.batch.demo import DEMO_PLANNERS, DEMO_SCENARIOS
    from vcnav_perception.output.report import format_table
    from vcnav_perception.scenario import load_scenario

    demo = shown("demo")
    scenarios = [_nudged(load_scenario(builtin_scenario(n)), ulps) for n in DEMO_SCENARIOS]
    assert all(
        np.any(s.uav.start != load_scenario(builtin_scenario(n)).uav.start)
        for s, n in zip(scenarios, DEMO_SCENARIOS, strict=True)
    )
    summaries = run_comparison(scenarios, DEMO_PLANNERS, tmp_path, run_plots=False)
    table = format_table(summaries, "markdown")
    assert drift(demo.split("\n\n")[0], table) == []


def test_work_folders_are_kept_per_code_so_no_block_resumes_stale_runs(tmp_path):
    from readme import code_stamp

    (tmp_path / "vcnav_perception").mkdir()
    (tmp_path / "data").mkdir()
    source, data = tmp_path / "vcnav_perception" / "a.py", tmp_path / "data" / "s.yaml"
    source.write_text("x = 1\n")
    data.write_text("a: 1\n")
    first = code_stamp(tmp_path)
    assert code_stamp(tmp_path) == first
    source.write_text("x = 2\n")
    assert code_stamp(tmp_path) != first
    source.write_text("x = 1\n")
    data.write_text("a: 2\n")
    assert code_stamp(tmp_path) != first
