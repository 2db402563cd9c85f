"""Figures: what they draw is where things were (checked on the artists, not the pixels)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull

from vcnav_perception._shared.resources import builtin_scenario
from vcnav_perception.output import plots
from vcnav_perception.scenario import load_scenario
from vcnav_perception.simulation import simulate
from vcnav_perception.world.collision import closest_approaches, sphere_mesh_clearance

pytestmark = pytest.mark.usefixtures("quiet_logs")


@pytest.fixture(scope="module")
def crowd():
    """A crowd of four drifting obstacles, passed one after the other (spheres: fast)."""
    sc = load_scenario(builtin_scenario("fig10_crowd_a")).with_overrides(duration=30.0)
    return simulate(sc, "vcone-modified", "spheres")


@pytest.fixture(scope="module")
def crossing():
    sc = load_scenario(builtin_scenario("single_crossing")).with_overrides(duration=25.0)
    return [simulate(sc, p, "spheres") for p in ("vcone-modified", "yab")]


def test_closest_approach_is_the_brute_force_minimum(crowd):
    sc, tr = crowd.scenario, crowd.trajectory
    approaches = closest_approaches(sc.obstacles, sc.uav.radius, tr["position"], tr["t"])
    assert len(approaches) == len(sc.obstacles) == 4
    for obstacle, approach in zip(sc.obstacles, approaches, strict=True):
        every = np.array(
            [
                sphere_mesh_clearance(p, sc.uav.radius, obstacle, float(t))
                for p, t in zip(tr["position"], tr["t"], strict=True)
            ]
        )
        assert approach.surface == pytest.approx(every.min(), abs=1e-12)
        assert approach.index == int(np.argmin(every))
        assert approach.t == pytest.approx(tr["t"][approach.index])
    # the per-step minimum over obstacles is the trajectory's clearance
    assert min(a.surface for a in approaches) == pytest.approx(np.nanmin(tr["clearance"]))
    # obstacles met one after the other: not one closest-approach time for all
    assert len({round(a.t, 1) for a in approaches}) >= 3


def test_closest_approach_without_obstacles_or_steps(crowd):
    sc = crowd.scenario
    assert closest_approaches(sc.obstacles, 0.25, np.zeros((0, 3)), np.zeros(0)) == []


def test_top_view_draws_each_obstacle_where_it_was_at_its_own_closest_approach(crowd):
    flight = plots._Flight.of(crowd)
    view = plots._top_view()
    fig, ax = plt.subplots()
    try:
        bounds, handles = plots._draw_view(ax, flight, view)
        dark = [p for p in ax.patches if isinstance(p, Polygon) and p.get_alpha() == 0.5]
        faint = [p for p in ax.patches if isinstance(p, Polygon) and p.get_alpha() == 0.1]
        texts = [t.get_text() for t in ax.texts]
    finally:
        plt.close(fig)
    sc = crowd.scenario
    assert len(dark) == len(faint) == len(sc.obstacles)
    for obstacle, approach, patch, start in zip(
        sc.obstacles, flight.approaches, dark, faint, strict=True
    ):
        xy = obstacle.world_mesh(approach.t).vertices[:, :2]
        hull = xy[ConvexHull(xy).vertices]
        np.testing.assert_allclose(patch.get_xy()[: len(hull)], hull)
        xy0 = obstacle.world_mesh(0.0).vertices[:, :2]
        np.testing.assert_allclose(start.get_xy()[: len(hull)], xy0[ConvexHull(xy0).vertices])
        assert f"{obstacle.name}\n{approach.t:.1f} s, {approach.surface:+.2f} m" in texts
    # the path: one segment per step, coloured by the mode of the step it starts at
    (path,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    segments = path.get_segments()
    assert len(segments) == len(crowd.trajectory["t"]) - 1
    np.testing.assert_allclose(segments[5][0], crowd.trajectory["position"][5, :2])
    colours = path.get_colors()
    modes = crowd.trajectory["mode"][:-1]
    avoid = np.flatnonzero(modes == "avoidance")
    assert avoid.size and np.allclose(colours[avoid[0], :3], to_rgb("tab:orange"))
    # time marks every 5 s on the path, labelled
    assert flight.mark_step == 5.0
    assert {"5 s", "10 s", "25 s"} <= set(texts)
    assert bounds.shape == (2, 2) and {h.get_label() for h in handles} >= {"avoidance", "goal"}


def test_moving_obstacle_tracks_carry_time_marks(crossing):
    flight = plots._Flight.of(crossing[0])
    np.testing.assert_allclose(flight.mark_times, [5.0, 10.0, 15.0, 20.0, 25.0])
    obstacle = crossing[0].scenario.obstacles[0]
    np.testing.assert_allclose(
        flight.mark_centers[:, 0], [obstacle.sphere_center(t) for t in flight.mark_times]
    )
    fig, ax = plt.subplots()
    try:
        plots._draw_view(ax, flight, plots._top_view())
        texts = [(t.get_text(), t.xy) for t in ax.texts]
    finally:
        plt.close(fig)
    marks = {text: xy for text, xy in texts if text in {"5", "10", "15", "20", "25"}}
    assert set(marks) == {"5", "10", "15", "20", "25"}
    np.testing.assert_allclose(marks["10"], obstacle.sphere_center(10.0)[:2])


def test_clearance_plot_keeps_the_minimum_rho_zero_and_mode_bands(crossing):
    result = crossing[0]
    tr = result.trajectory
    fig, ax = plt.subplots()
    try:
        ylim = plots._clearance_range(result)
        handles = plots._draw_clearance(ax, result, ylim, float(tr["t"][-1]))
        lines = {line.get_label(): line for line in ax.lines}
        spans = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax.patches)
    finally:
        plt.close(fig)
    low = np.nanmin(np.concatenate([tr["clearance"], tr["sphere_clearance"]]))
    assert ylim[0] < min(low, 0.0) and ylim[1] >= result.scenario.cones.height
    rho = result.summary["clearance_m"]
    assert rho == 0.25
    np.testing.assert_allclose(lines[f"perception clearance ρ = {rho:g} m"].get_ydata(), rho)
    np.testing.assert_allclose(lines["contact (0 m)"].get_ydata(), 0.0)
    # the bands tile the flight, one per run of a mode
    modes = tr["mode"][:-1]
    runs = 1 + int(np.count_nonzero(modes[1:] != modes[:-1]))
    assert len(spans) == runs
    assert spans[0][0] == 0.0 and spans[-1][1] == pytest.approx(tr["t"][-1])
    assert {h.get_label() for h in handles} >= {"destination steps", "avoidance steps"}


def test_run_figures_are_written(crossing, tmp_path):
    files = plots.plot_run(crossing[0], tmp_path)
    assert set(files) == {"top_view", "side_view", "clearance"}
    for path in files.values():
        assert path.stat().st_size > 10_000
    assert not (tmp_path / "trajectory_3d.png").exists()


def test_comparison_has_a_panel_per_planner_on_shared_axes(crossing, tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)
    files = plots.plot_comparison(crossing, tmp_path, "x")
    assert set(files) == {"top_view", "clearance"}
    try:
        for fig in figures:
            axes = [ax for ax in fig.axes if ax.get_visible()]
            assert len(axes) == 2
            assert axes[0].get_xlim() == axes[1].get_xlim()
            assert axes[0].get_ylim() == axes[1].get_ylim()
            for ax, result in zip(axes, crossing, strict=True):
                s = result.summary
                title = ax.get_title()
                assert title.startswith(f"{s['planner']} / spheres: {s['outcome']}")
                if s["reached"]:
                    assert f"goal at {s['time_to_goal_s']:.1f} s" in title
        top = figures[0].axes[0]
        for result in crossing:  # every path inside the shared limits
            p = result.trajectory["position"]
            assert top.get_xlim()[0] <= p[:, 0].min() and p[:, 0].max() <= top.get_xlim()[1]
            assert top.get_ylim()[0] <= p[:, 1].min() and p[:, 1].max() <= top.get_ylim()[1]
    finally:
        for fig in figures:
            plt.close(fig)


def test_planner_colours_are_fixed_for_built_ins_and_stable_for_plug_ins():
    assert plots.planner_color("vcone") == "tab:blue"
    assert plots.planner_color("yab") == "tab:orange"
    builtin = {plots.planner_color(n) for n in ("vcone", "vcone-modified", "wsg", "yab")}
    assert len(builtin) == 4
    names = [f"plugin-{i}" for i in range(40)]
    colours = [plots.planner_color(n) for n in names]
    assert colours == [plots.planner_color(n) for n in names]  # deterministic
    assert set(colours) <= set(plots._PLUGIN_CYCLE) and not set(colours) & builtin
    assert len(set(colours)) >= 5  # spread over the cycle, not one colour for every plug-in


@pytest.mark.parametrize(
    ("duration", "step"), [(8.0, 1.0), (20.0, 2.0), (40.0, 5.0), (60.0, 5.0), (90.0, 10.0),
                           (600.0, 60.0), (1800.0, 180.0)]
)  # fmt: skip
def test_time_mark_step(duration, step):
    assert plots.time_mark_step(duration) == step
    assert duration / step <= 12


def test_a_run_shorter_than_one_time_mark_plots(tmp_path):
    """Regression (fuzz): a flight that ends before the first time mark had no marks to
    draw, and the empty array of obstacle positions at the marks could not be shaped."""
    sc = load_scenario(builtin_scenario("fig08_single")).with_overrides(duration=0.5)
    result = simulate(sc, "wsg")
    assert result.trajectory["t"][-1] < plots.time_mark_step(0.5)
    files = plots.plot_run(result, tmp_path)
    assert all(path.stat().st_size > 10_000 for path in files.values())


@pytest.mark.parametrize("level", [0.0, 1.0])
def test_free_fraction_legend_is_off_every_line(level):
    """Every frame blocked (all lines at 0) or free (at 1): the cones' legend covers no
    part of the axes the lines run in."""
    from vcnav_perception.output.plots import free_fraction_figure

    x = np.arange(20.0)
    fractions = np.full((20, 4), level)
    fig = free_fraction_figure(x, fractions, ["fallback"] * 20, (5, 10, 15, 20))
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        legend = ax.get_legend().get_window_extent()
        frame = ax.get_window_extent()
        overlap_w = min(legend.x1, frame.x1) - max(legend.x0, frame.x0)
        overlap_h = min(legend.y1, frame.y1) - max(legend.y0, frame.y0)
        assert overlap_w <= 0 or overlap_h <= 0
    finally:
        plt.close(fig)


def test_labels_are_placed_as_after_a_full_draw(crowd, crossing, tmp_path, monkeypatch):
    """``_place_tags`` settles the layout without drawing the figure; the labels land where
    they land when the whole figure is drawn first (as it once was)."""
    place = plots._place_tags
    placed: dict[bool, list] = {True: [], False: []}

    def recording(drawn_first: bool):
        def run(fig, tags):
            if drawn_first:
                fig.canvas.draw()
            place(fig, tags)
            placed[drawn_first].append(
                [(t.label.get_position(), t.label.get_ha(), t.label.get_va()) for t in tags]
            )

        return run

    monkeypatch.setattr(plots, "_save", lambda fig, path: plt.close(fig) or path)
    for drawn_first in (True, False):
        monkeypatch.setattr(plots, "_place_tags", recording(drawn_first))
        plots.plot_comparison([crowd], tmp_path, "crowd")
        plots.plot_comparison(crossing, tmp_path, "crossing")
    assert sum(len(tags) for tags in placed[True]) >= 5  # labels to place
    assert placed[False] == placed[True]
