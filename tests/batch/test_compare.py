"""Comparison runs: each scenario's figures are drawn as soon as its own flights are in, not
after every flight of the run; in a serial run, in a process of their own beside the flights,
the same files as drawn in the run's own process."""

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
    monkeypatch.setattr(compare, "_draw_beside", lambda workers, backend: False)  # here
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


@pytest.mark.slow
def test_a_serial_runs_figures_drawn_beside_it_are_the_same_files(tmp_path, capsys, monkeypatch):
    """Figures drawn by the side process are byte-identical to those drawn in the run's own
    process, recorded in the ledger as those are (a resume draws nothing again), and the run's
    own process draws none of them."""
    args = ["compare", "fig08_single", "fig09_moving", "--planners", "vcone,wsg", "--perception",
            "spheres", "--no-run-plots", "-q"]  # fmt: skip
    here = tmp_path / "here"
    monkeypatch.setattr(compare, "_draw_beside", lambda workers, backend: False)
    assert main([*args, "--out", str(here)]) == 0, capsys.readouterr().err
    monkeypatch.undo()
    assert compare._draw_beside(1, "pool")  # this machine has a core to spare
    kinds: list[str] = []
    task = compare._task
    monkeypatch.setattr(compare, "_task", lambda t: kinds.append(t[0]) or task(t))
    sent: list[str] = []

    class Recording(compare.SideProcess):
        def send(self, key, job):
            sent.append(key[0])
            super().send(key, job)

    monkeypatch.setattr(compare, "SideProcess", Recording)
    beside = tmp_path / "beside"
    assert main([*args, "--out", str(beside)]) == 0, capsys.readouterr().err
    assert kinds == ["fly"] * 4  # this process flew and drew nothing
    assert sent == ["fig08-single", "fig09-moving"]  # each sent once its flights were in
    pngs = sorted(p.name for p in here.glob("*.png"))
    assert len(pngs) == 4 and pngs == sorted(p.name for p in beside.glob("*.png"))
    for name in pngs:
        assert (here / name).read_bytes() == (beside / name).read_bytes(), name
    stamps = {p: p.stat().st_mtime_ns for p in beside.glob("*.png")}
    assert main([*args, "--out", str(beside), "--resume"]) == 0
    assert {p: p.stat().st_mtime_ns for p in beside.glob("*.png")} == stamps


def test_figures_go_beside_only_from_programs_a_worker_may_import_again(tmp_path, monkeypatch):
    """A worker imports the program's ``__main__`` again: a script of one's own (maybe with no
    ``__main__`` guard) keeps its figures in its own process."""
    import sys
    import sysconfig
    import types
    from pathlib import Path

    def program(path, name=None):
        main = types.ModuleType("__main__")
        if path is not None:
            main.__file__ = str(path)
        main.__spec__ = None if name is None else types.SimpleNamespace(name=name)
        return main

    scripts = Path(sysconfig.get_path("scripts"))
    cases = [
        (program(None), True),  # an interactive session, a notebook
        (program(tmp_path / "__main__.py", "vcnav_perception.cli.__main__"), True),  # -m pkg
        (program(scripts / "vcnav"), True),  # an installed console script
        (program(tmp_path / "mine.py"), False),  # a script of one's own
        (program(tmp_path / "mine.py", "mine"), False),  # python -m mine
    ]
    for module, guarded in cases:
        monkeypatch.setitem(sys.modules, "__main__", module)
        assert compare._main_is_guarded() is guarded, module
    monkeypatch.setattr(compare, "spare_core", lambda: True)
    assert compare._draw_beside(1, "pool") is False  # the last case: a script of one's own
    monkeypatch.setitem(sys.modules, "__main__", cases[0][0])
    assert compare._draw_beside(1, "pool") is True
    assert compare._draw_beside(2, "pool") is False and compare._draw_beside(1, "ray") is False
