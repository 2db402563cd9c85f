"""The clutter tracking bench (vcnav_perception/bench/tracking.py, ``clutter``): its log is
written flight by flight and a resumed run flies only what the log does not hold. The
flights are stand-ins here (the bench's figures come from real flights, never asserted)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vcnav_perception.bench import tracking


def _stand_in(calls: list[tuple[str, str, str, str]]) -> Any:
    def flight(task: tuple[str, str, str, str]) -> dict[str, Any]:
        calls.append(task)
        path, planner, sensor, prediction = task
        reached = not path.endswith("b.yaml")
        return {
            "file": path, "scenario": Path(path).stem, "planner": planner, "sensor": sensor,
            "prediction": prediction, "outcome": "reached" if reached else "collided",
            "safe": reached, "time_to_goal_s": 30.0 if reached else None,
            "tracking": {"in_view": 10, "tracked_in_view_share": 0.5, "missed": 5,
                         "in_view_on_entry": 4, "missed_on_entry": 3,
                         "false_track_ids": 0, "false_tracks": 0, "id_switches": 0,
                         "position_error_median": 0.1, "velocity_error_median": 0.2},
            "health": {"degraded": False},
            "position_errors": [0.1, 0.3], "velocity_errors": [0.2],
            "wall_s": 1.0,
        }  # fmt: skip

    return flight


def test_clutter_resume_flies_only_what_the_log_lacks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[str, str, str, str]] = []
    monkeypatch.setattr(tracking, "_clutter_flight", _stand_in(calls))
    log = tmp_path / "flights.jsonl"
    paths = ["s/a.yaml", "s/b.yaml"]
    _, summary = tracking.clutter_rows(paths, ["p"], ["d435"], log_path=log)
    assert len(calls) == 2 and len(log.read_text().splitlines()) == 2
    assert summary[0]["safe"] == "1/2"
    # an interrupted run: the log holds only its first flight
    log.write_text(log.read_text().splitlines()[0] + "\n")
    calls.clear()
    rows2, summary2 = tracking.clutter_rows(
        paths, ["p"], ["d435", "kinect_v1"], log_path=log, resume=True
    )
    assert calls == [
        ("s/a.yaml", "p", "kinect_v1", "tracked"),
        ("s/b.yaml", "p", "d435", "tracked"),
        ("s/b.yaml", "p", "kinect_v1", "tracked"),
    ]
    assert [(r["scenario"], r["sensor"]) for r in rows2] == [
        ("a", "d435"), ("a", "kinect_v1"), ("b", "d435"), ("b", "kinect_v1"),
    ]  # fmt: skip
    assert [s["safe"] for s in summary2] == ["1/2", "1/2"]
    assert len(log.read_text().splitlines()) == 4
    # another prediction is another flight
    calls.clear()
    tracking.clutter_rows(paths[:1], ["p"], ["d435"], log_path=log, resume=True,
                          prediction="oracle")  # fmt: skip
    assert calls == [("s/a.yaml", "p", "d435", "oracle")]


def test_markdown_table_formats_floats_and_missing_values() -> None:
    table = tracking.markdown_table([{"a": 0.12345, "b": None, "c": "x"}])
    assert table.splitlines() == ["| a | b | c |", "|---|---|---|", "| 0.123 | - | x |"]
    assert tracking.markdown_table([]) == ""


def test_flight_lines_round_trip_through_the_log(tmp_path: Path) -> None:
    flights = [_stand_in([])(("s/a.yaml", "p", "d435", "tracked"))]
    log = tmp_path / "f.jsonl"
    log.write_text("".join(json.dumps(f) + "\n" for f in flights))
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    _, summary = tracking.clutter_rows([], flights=lines)
    assert summary == [
        {"planner": "p", "sensor": "d435", "safe": "1/1", "centre med": 0.2, "centre p95": 0.29,
         "vel med": 0.2, "vel p95": 0.2, "tracked in view": 0.5, "missed": 5,
         "missed on entry": 3, "tracked after entry": 0.667, "false ids": 0,
         "false frames": 0, "switches": 0, "degraded runs": 0},
    ]  # fmt: skip


def test_consistency_rows_pool_the_normalised_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    """Shares within 1 and 2 sigma and the mean square, per flight and pooled per sensor and
    noise setting; the whole-view errors by range band."""

    def flight(task: tuple[str, str, str]) -> list[dict[str, Any]]:
        path, planner, sensor = task
        rows = []
        for noise, scale in (("old", 0.5), ("new", 1.0)):
            rows.append({
                "file": path, "scenario": Path(path).stem, "planner": planner,
                "sensor": sensor, "noise": noise,
                "pos": [scale * x for x in (0.5, -1.5, 3.0)], "vel": [scale * 0.5] * 3,
                "meas": [0.01, -0.02, 0.2], "range": [4.0, 4.0, 8.0],
            })  # fmt: skip
        return rows

    monkeypatch.setattr(tracking, "_consistency_flight", flight)
    rows, summary = tracking.consistency_rows(["a.yaml", "b.yaml"], "p", ["d435"])
    assert len(rows) == 4 and len(summary) == 2
    new = next(s for s in summary if s["noise"] == "new")
    assert new["pos n"] == 6
    assert new["pos <=1s"] == pytest.approx(1 / 3, abs=1e-3)
    assert new["pos <=2s"] == pytest.approx(2 / 3, abs=1e-3)
    assert new["pos NEES/axis"] == pytest.approx((0.25 + 2.25 + 9.0) / 3, abs=0.01)
    assert new["vel <=1s"] == 1.0
    old = next(s for s in summary if s["noise"] == "old")
    assert old["pos <=1s"] == pytest.approx(2 / 3, abs=1e-3)
    assert new["meas p68 3-5 m"] is not None and new["meas p68 0-3 m"] is None
    assert new["meas p68 7-12 m"] == pytest.approx(0.2)
