"""Comparison runs: each scenario's figures are drawn as soon as its own flights are in, not
after every flight of the run."""

from __future__ import annotations

import pytest

import vcnav_perception.batch.compare as compare
from vcnav_perception.cli.commands import main


@pytest.mark.slow
def test_a_scenarios_figures_are_drawn_once_its_flights_are_in(tmp_path, capsys, monkeypatch):
    calls: list[str] = []
    fly, plot = compare._fly, compare._plot

    def flying(run):
        calls.append(f"fly {run.scenario.name}")
        return fly(run)

    def plotting(job):
        calls.append(f"plot {job[2]}")
        return plot(job)

    monkeypatch.setattr(compare, "_fly", flying)
    monkeypatch.setattr(compare, "_plot", plotting)
    out = tmp_path / "cmp"
    code = main(["compare", "fig08_single", "fig09_moving", "--planners", "vcone,wsg",
                 "--perception", "spheres", "--no-run-plots", "--out", str(out), "-q"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert calls == [
        "fly fig08-single", "fly fig08-single", "plot fig08-single",
        "fly fig09-moving", "fly fig09-moving", "plot fig09-moving",
    ]  # fmt: skip
    for name in ("fig08-single", "fig09-moving"):
        assert (out / f"{name}_top_view.png").stat().st_size > 1000
    # resumed with nothing new: no flight and no figure again
    calls.clear()
    code = main(["compare", "fig08_single", "fig09_moving", "--planners", "vcone,wsg",
                 "--perception", "spheres", "--no-run-plots", "--out", str(out), "-q",
                 "--resume"])  # fmt: skip
    assert code == 0 and calls == []
