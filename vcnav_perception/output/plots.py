"""Figures of runs (PNG, matplotlib's Agg backend) that show what happened, where and when.

One run (:func:`plot_run`):

* ``top_view.png`` — the UAV's path from above, coloured by mode (destination, avoidance,
  fallback), with time marks; every obstacle's track (faded, with the same time marks) and
  its footprint where it was at the UAV's closest approach to *that* obstacle (darker),
  joined to the UAV's position at that instant and labelled with the time and the clearance;
  contact steps as red crosses drawn under the labels;
* ``side_view.png`` — the same projected onto the vertical plane through the start and the
  goal (distance along start -> goal against height);
* ``clearance.png`` — the clearance to the closest obstacle over time (UAV sphere to mesh
  surface, FCL, and to covering spheres), with the collision line at 0, the perception
  clearance ``rho`` and the mode of every step as background bands; the y range holds the
  minimum and the cones' reach (``h + rho``), and the minimum is marked.

Several planners on one scenario (:func:`plot_comparison`, the paper's Figs. 10-13): the same
top view and clearance plot, one panel per planner on shared axes, each titled with the
planner, its outcome and its time.

A processed depth sequence (:func:`plot_free_fraction`): the share of free boundaries of each
cone over the frames, with the mode of each frame. The perception accuracy report
(:func:`plot_accuracy_vs_noise`, :func:`plot_accuracy_per_frame`): error rates against the
noise scale, and per frame of a sequence.

Planner colours (:func:`planner_color`): fixed for the built-in planners, and for any other
(plug-in) name a colour from a fixed cycle chosen by a hash of the name, so a plug-in keeps
its colour across figures and runs.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from matplotlib.text import Text
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from .._shared.files import atomic_output
from ..simulation import SimulationResult
from ..world.collision import Approach, closest_approaches

__all__ = [
    "MODE_COLORS",
    "PLANNER_COLORS",
    "free_fraction_figure",
    "planner_color",
    "plot_accuracy_per_frame",
    "plot_accuracy_vs_noise",
    "plot_comparison",
    "plot_free_fraction",
    "plot_run",
    "time_mark_step",
]

FloatArray = NDArray[np.float64]

#: Colours of the built-in planners.
PLANNER_COLORS: dict[str, str] = {
    "vcone": "tab:blue",
    "vcone-modified": "tab:green",
    "wsg": "tab:red",
    "yab": "tab:orange",
}
#: Colours for other planners, picked by a hash of the name.
_PLUGIN_CYCLE: tuple[str, ...] = (
    "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray",
    "#1b9e77", "#7570b3", "#e7298a", "#66a61e",
)  # fmt: skip
#: Colours of the modes, in paths, bands and the sequence plot.
MODE_COLORS: dict[str, str] = {
    "destination": "tab:green",
    "avoidance": "tab:orange",
    "fallback": "tab:red",
    "invalid": "0.6",
}
_OBSTACLE = "0.45"
_TRACK = "0.6"
_COLLISION = "red"
_TRACK_SAMPLES = 400  # points per obstacle track


def planner_color(name: str) -> str:
    """A planner's colour: :data:`PLANNER_COLORS` for the built-ins, else one of a fixed
    cycle chosen by the CRC-32 of the name (the same for a name in every figure and run)."""
    if name in PLANNER_COLORS:
        return PLANNER_COLORS[name]
    return _PLUGIN_CYCLE[zlib.crc32(name.encode("utf-8")) % len(_PLUGIN_CYCLE)]


def time_mark_step(duration: float, max_marks: int = 12) -> float:
    """Seconds between time marks: the first of 1, 2, 5, 10, 20, 30, 60 s (then whole
    minutes) that gives at most ``max_marks`` marks over ``duration`` (s): 5 s for flights of
    up to a minute, 10 s up to two."""
    for step in (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0):
        if duration / step <= max_marks:
            return step
    return 60.0 * math.ceil(duration / max_marks / 60.0)


# ----------------------------------------------------------------------------- views
@dataclass(frozen=True)
class _View:
    """A projection of world points onto a figure's two axes."""

    name: str
    xlabel: str
    ylabel: str
    origin: FloatArray
    u: FloatArray  # world direction of the figure's x axis
    v: FloatArray  # world direction of the figure's y axis

    def __call__(self, points: FloatArray) -> FloatArray:
        """(..., 3) world points -> (..., 2) figure coordinates, m."""
        d = np.asarray(points, dtype=np.float64) - self.origin
        return np.stack([d @ self.u, d @ self.v], axis=-1)


def _top_view() -> _View:
    zero = np.zeros(3)
    return _View("top", "x [m]", "y [m]", zero, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))


def _side_view(start: FloatArray, goal: FloatArray) -> _View:
    """Distance along the horizontal start -> goal direction, against height ``z``."""
    along = np.array([goal[0] - start[0], goal[1] - start[1], 0.0])
    norm = float(np.linalg.norm(along))
    along = along / norm if norm > 1e-9 else np.array([1.0, 0, 0])
    origin = np.array([start[0], start[1], 0.0])
    return _View("side", "along start → goal [m]", "z [m]", origin, along, np.array([0, 0, 1.0]))


def _outline(points: FloatArray) -> FloatArray:
    """The convex outline of 2D points (the points themselves when they are degenerate)."""
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return points


# ----------------------------------------------------------------------------- the flight
@dataclass(frozen=True)
class _Flight:
    """What the figures of one run draw, computed once."""

    result: SimulationResult
    approaches: list[Approach]
    track_times: FloatArray  # (S,) s
    tracks: FloatArray  # (S, K, 3) covering-sphere centres
    mark_step: float  # s between time marks
    mark_times: FloatArray  # (J,) s, the marks after t = 0
    mark_centers: FloatArray  # (J, K, 3) covering-sphere centres at the marks

    @classmethod
    def of(cls, result: SimulationResult, mark_step: float | None = None) -> _Flight:
        tr, sc = result.trajectory, result.scenario
        t_end = float(tr["t"][-1]) if len(tr["t"]) else 0.0
        times = np.linspace(0.0, max(t_end, sc.dt), _TRACK_SAMPLES)
        tracks = np.array([sc.obstacles.sphere_centers(float(t)) for t in times])
        approaches = closest_approaches(sc.obstacles, sc.uav.radius, tr["position"], tr["t"])
        step = time_mark_step(max(t_end, sc.dt)) if mark_step is None else mark_step
        marks = np.arange(step, t_end + 1e-9, step)
        centers = np.array([sc.obstacles.sphere_centers(float(t)) for t in marks])
        centers = centers.reshape(len(marks), len(sc.obstacles), 3)
        return cls(result, approaches, times, tracks, step, marks, centers)


def _mode_segments(
    ax: Any, xy: FloatArray, modes: NDArray[Any], lw: float = 1.8, zorder: float = 3
) -> set[str]:
    """The path as segments coloured by the mode of the step each starts at; returns the
    modes drawn."""
    if len(xy) < 2:
        return set()
    seg_modes = modes[:-1]
    colours = [MODE_COLORS.get(m, "0.3") for m in seg_modes]
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    ax.add_collection(
        LineCollection(
            list(segments), colors=colours, linewidths=lw, zorder=zorder, capstyle="round"
        )
    )
    return {m for m in seg_modes if m in MODE_COLORS}


def _label(ax: Any, xy: Any, text: str, **kwargs: Any) -> Any:
    """Text on a light box, above everything else (marks never bury it)."""
    return ax.annotate(
        _plain(text),
        xy,
        fontsize=kwargs.pop("fontsize", 6.5),
        zorder=10,
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "lw": 0.5, "alpha": 0.85},
        **kwargs,
    )


@dataclass
class _Tag:
    """An obstacle's label, to be placed once the axes are laid out (:func:`_place_tags`):
    pointing at ``centre`` from outside its covering circle (``radius``, m), preferably on
    the side ``away`` (a unit 2D direction) from the UAV."""

    label: Any
    centre: FloatArray
    radius: float
    away: FloatArray
    patch: Any = None  # the obstacle's footprint, which labels should not cover either
    path: FloatArray | None = None  # (T, 2) the UAV's path (data), also best left uncovered


def _place_tags(fig: Any, tags: Sequence[_Tag]) -> None:
    """Move every obstacle label to the first spot around its obstacle, inside the axes, where
    it covers no obstacle footprint, no label placed before it and none of the UAV's path
    (tried: the side away from the UAV, then turning by 45 degree steps, at four distances;
    else the spot of least overlap); a thin line joins each label to its obstacle."""
    if not tags:
        return
    # what a draw would settle first, without drawing: the equal-aspect axes boxes (the
    # figure has no layout engine, nothing else moves them), so display coordinates are
    # final, then each label's offset-points transform from its anchor there
    for ax in fig.axes:
        if ax.get_visible():
            ax.apply_aspect()
    renderer = fig.canvas.get_renderer()
    for tag in tags:
        tag.label.update_positions(renderer)
    to_points = 72.0 / fig.dpi
    placed: list[Any] = [t.patch.get_window_extent(renderer) for t in tags if t.patch is not None]
    for tag in tags:
        ax = tag.label.axes
        base = math.atan2(tag.away[1], tag.away[0])
        rim = tag.centre + np.array([tag.radius, 0.0])
        edge = ax.transData.transform(rim) - ax.transData.transform(tag.centre)
        r = float(np.hypot(*edge)) * to_points  # the covering radius in points
        frame = ax.get_window_extent(renderer)
        path = None if tag.path is None else ax.transData.transform(tag.path)
        best, best_overlap = None, math.inf
        for dist in (r + 6.0, r + 26.0, r + 48.0, r + 75.0):
            for turn in (0, 45, -45, 90, -90, 135, -135, 180):
                angle = base + math.radians(turn)
                offset = (dist * math.cos(angle), dist * math.sin(angle))
                _aim(tag.label, offset)
                box = Text.get_window_extent(tag.label, renderer).expanded(1.04, 1.1)
                outside = box.width * box.height - _area(box, frame)  # off the axes: worse
                overlap = sum(_area(box, other) for other in placed) + 2.0 * outside
                if path is not None:  # each covered path point counts as a little overlap
                    inside = (path[:, 0] >= box.x0) & (path[:, 0] <= box.x1)
                    inside &= (path[:, 1] >= box.y0) & (path[:, 1] <= box.y1)
                    overlap += 4.0 * float(np.count_nonzero(inside))
                if overlap < best_overlap:
                    best, best_overlap = offset, overlap
                if overlap == 0.0:
                    break
            if best_overlap == 0.0:
                break
        _aim(tag.label, best)
        placed.append(Text.get_window_extent(tag.label, renderer))


def _aim(label: Any, offset: Any) -> None:
    """Put ``label`` at ``offset`` points from its anchor, aligned away from it."""
    dx, dy = offset
    label.set_position(offset)
    label.set_ha("left" if dx > 0.3 * abs(dy) else "right" if dx < -0.3 * abs(dy) else "center")
    label.set_va("bottom" if dy > 0.3 * abs(dx) else "top" if dy < -0.3 * abs(dx) else "center")


def _area(a: Any, b: Any) -> float:
    """Overlap area of two display boxes (0 when apart)."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(w, 0.0) * max(h, 0.0)


def _plain(text: str) -> str:
    """``text`` drawn as it is: ``$`` would start matplotlib's math mode."""
    return text.replace("$", r"\$")


def _draw_obstacles(ax: Any, flight: _Flight, view: _View, tags: list[_Tag]) -> list[FloatArray]:
    """Tracks (faded, with time marks), footprints at t = 0 (faint) and at the closest
    approach (dark, joined to the UAV there); their labels are added to ``tags`` (placed
    later by :func:`_place_tags`). Returns the drawn outlines (for limits)."""
    result = flight.result
    sc, tr = result.scenario, result.trajectory
    outlines: list[FloatArray] = []
    path = view(tr["position"])
    for k, (obstacle, approach) in enumerate(zip(sc.obstacles, flight.approaches, strict=True)):
        track = view(flight.tracks[:, k])
        ax.plot(track[:, 0], track[:, 1], color=_TRACK, lw=0.8, ls=(0, (2, 2)), zorder=1)
        if np.ptp(track, axis=0).max() > 1e-6 and len(flight.mark_times):  # it moves
            at_marks = view(flight.mark_centers[:, k])
            ax.scatter(*at_marks.T, s=6, color=_TRACK, zorder=1, linewidths=0)
            for t, (x, y) in zip(flight.mark_times, at_marks, strict=True):
                ax.annotate(f"{t:g}", (x, y), fontsize=4.5, color="0.5", zorder=1,
                            xytext=(2, -5), textcoords="offset points")  # fmt: skip
        start = _outline(view(obstacle.world_mesh(0.0).vertices))
        ax.add_patch(Polygon(start, closed=True, fc=_OBSTACLE, alpha=0.1, ec="none", zorder=0))
        near = _outline(view(obstacle.world_mesh(approach.t).vertices))
        footprint = ax.add_patch(
            Polygon(near, closed=True, fc=_OBSTACLE, alpha=0.5, ec="0.25", lw=0.6, zorder=2)
        )
        outlines += [start, near]
        uav = view(tr["position"][approach.index])
        centre = view(obstacle.sphere_center(approach.t))
        ax.plot(*np.stack([uav, centre]).T, color="0.25", lw=0.6, ls=":", zorder=4)
        sphere = Circle((float(uav[0]), float(uav[1])), sc.uav.radius, fc="none", ec="0.15")
        sphere.set(lw=0.7, zorder=4)
        ax.add_patch(sphere)
        text = f"{obstacle.name}\n{approach.t:.1f} s, {approach.surface:+.2f} m"
        label = _label(ax, centre, text, xytext=(0.0, 0.0), textcoords="offset points",
                       arrowprops={"arrowstyle": "-", "color": "0.35", "lw": 0.5,
                                   "shrinkA": 0.0, "shrinkB": 0.0})  # fmt: skip
        away = centre - uav
        norm = float(np.linalg.norm(away))
        away = away / norm if norm > 1e-9 else np.array([0.0, 1.0])
        tags.append(_Tag(label, centre, obstacle.radius, away, footprint, path))
    return outlines


def _draw_uav(ax: Any, flight: _Flight, view: _View) -> tuple[FloatArray, list[Any]]:
    """The path by mode, time marks, contacts, start and goal; returns the path (figure
    coordinates) and the legend entries of what was drawn."""
    result = flight.result
    tr, uav = result.trajectory, result.scenario.uav
    xy = view(tr["position"])
    modes = _mode_segments(ax, xy, tr["mode"])
    marks = flight.mark_times
    if len(marks) and len(tr["t"]):
        idx = np.searchsorted(tr["t"], marks - 1e-9).clip(0, len(xy) - 1)
        idx = idx[tr["t"][idx] <= marks + 1e-6]
        ax.scatter(*xy[idx].T, s=9, color="k", zorder=5, linewidths=0)
        for i in idx:
            ax.annotate(f"{tr['t'][i]:g} s", xy[i], fontsize=5.5, zorder=5,
                        xytext=(3, 3), textcoords="offset points")  # fmt: skip
    hit = tr["clearance"] <= 0
    if hit.any():  # contact steps: a red band under the path, a cross where each begins
        band = np.where(hit[:, None], xy, np.nan)
        ax.plot(*band.T, color=_COLLISION, lw=5, alpha=0.35, zorder=2.5, solid_capstyle="round")
        first = hit & ~np.concatenate([[False], hit[:-1]])
        ax.scatter(*xy[first].T, s=40, marker="x", color=_COLLISION, lw=1.5, zorder=6)
    ax.plot(*view(uav.start), "k^", ms=6, zorder=7)
    ax.plot(*view(uav.goal), "k*", ms=10, zorder=7)
    handles: list[Any] = [Line2D([], [], color=MODE_COLORS[m], lw=2, label=m)
                          for m in MODE_COLORS if m in modes]  # fmt: skip
    handles += [
        Line2D([], [], marker="^", color="k", ls="", label="start"),
        Line2D([], [], marker="*", color="k", ls="", ms=9, label="goal"),
        Line2D([], [], marker="o", color="k", ls="", ms=3, label=f"every {flight.mark_step:g} s"),
    ]
    if len(result.scenario.obstacles):
        handles += [
            Patch(fc=_OBSTACLE, alpha=0.5, ec="0.25", label="obstacle at closest approach"),
            Line2D([], [], marker="o", mfc="none", color="0.15", ls=":", lw=0.7,
                   label="UAV sphere there"),
            Line2D([], [], color=_TRACK, ls=(0, (2, 2)), label="obstacle track"),
        ]  # fmt: skip
    if hit.any():
        handles.append(Line2D([], [], marker="x", color=_COLLISION, lw=5, alpha=0.6,
                              label="in contact (x: contact begins)"))  # fmt: skip
    return xy, handles


def _draw_view(
    ax: Any, flight: _Flight, view: _View, tags: list[_Tag] | None = None
) -> tuple[FloatArray, list[Any]]:
    """One view of a flight; returns the data bounds ``[[x0, y0], [x1, y1]]`` (m) and the
    legend entries. Obstacle labels go to ``tags`` for :func:`_place_tags`."""
    outlines = _draw_obstacles(ax, flight, view, [] if tags is None else tags)
    xy, handles = _draw_uav(ax, flight, view)
    tracks = view(flight.tracks.reshape(-1, 3)) if flight.tracks.size else np.empty((0, 2))
    pts = np.vstack([xy, tracks, *outlines])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(view.xlabel)
    ax.set_ylabel(view.ylabel)
    ax.grid(alpha=0.25, lw=0.5)
    return np.stack([pts.min(axis=0), pts.max(axis=0)]), handles


def _set_limits(
    ax: Any, bounds: FloatArray, min_span: float = 4.0, min_aspect: float = 0.0
) -> None:
    """Axis limits holding ``bounds`` with a margin, each axis at least ``min_span`` m and the
    vertical one at least ``min_aspect`` times the horizontal (room for the labels)."""
    lo, hi = bounds
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, min_span / 2)
    half[1] = max(half[1], min_aspect * half[0])
    half = half + 0.04 * half.max()
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])


def _outside_legend(ax: Any, handles: list[Any]) -> None:
    ax.legend(handles=handles, fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0, framealpha=0.9)  # fmt: skip


def _title(result: SimulationResult) -> str:
    """``planner / perception: outcome, time`` of one run."""
    s = result.summary
    if s["reached"] and s["time_to_goal_s"] is not None:
        when = f"goal at {s['time_to_goal_s']:.1f} s"
    else:
        when = f"ended at {s['simulated_time_s']:.1f} s"
    hits = f", {s['collisions']} collision{'s' * (s['collisions'] != 1)}" if s["collided"] else ""
    return f"{s['planner']} / {s['perception']}: {s['outcome']}{hits}, {when}"


def _save(fig: Any, path: Path) -> Path:
    """Write ``fig`` as a PNG cropped to what it draws, and close it.

    The crop is the figure's tight box found with the canvas's renderer (laid out already
    when :func:`_place_tags` drew it) and passed to ``savefig``: ``bbox_inches="tight"``
    would first draw the whole figure once more, unseen, to find the same box (measured
    on ``plot_comparison``: that draw was about a quarter of its time)."""
    try:
        box = fig.get_tightbbox(fig.canvas.get_renderer())
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches=box.padded(plt.rcParams["savefig.pad_inches"]))
    finally:
        plt.close(fig)
    return path


def _figure_size(
    views: Sequence[_View], flight: _Flight, panels: int = 1, min_aspect: float = 0.25
) -> tuple[float, float]:
    """Width and height (in) of a figure of the view's data aspect, within reason."""
    xy = views[0](flight.result.trajectory["position"])
    extent = np.ptp(np.vstack([xy, views[0](flight.tracks.reshape(-1, 3))]), axis=0)
    aspect = float(np.clip(extent[1] / max(extent[0], 1e-6), min_aspect, 1.2))
    cols = 1 if panels == 1 else 2
    rows = math.ceil(panels / cols)
    width = 9.0 if cols == 1 else 12.0
    return width, min(1.6 + rows * 0.85 * (width / cols) * aspect, 22.0)


# ----------------------------------------------------------------------------- clearance
def _mode_bands(ax: Any, t: FloatArray, modes: NDArray[Any]) -> set[str]:
    """Background bands over the steps of each mode; returns the modes drawn."""
    if len(t) < 2:
        return set()
    step_modes = modes[:-1]
    change = np.flatnonzero(step_modes[1:] != step_modes[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(step_modes)]])
    drawn = set()
    for a, b in zip(starts, ends, strict=True):
        mode = step_modes[a]
        if mode in MODE_COLORS:
            ax.axvspan(t[a], t[b], color=MODE_COLORS[mode], alpha=0.13, lw=0, zorder=0)
            drawn.add(mode)
    return drawn


def _clearance_range(result: SimulationResult) -> tuple[float, float]:
    """y range of a clearance plot: the lowest value drawn (and 0) with a margin, up to the
    cones' reach ``h + rho`` (the range the planner reacts to), at least 1 m above the
    minimum."""
    sc, tr = result.scenario, result.trajectory
    values = np.concatenate([tr["clearance"], tr["sphere_clearance"]])
    values = values[np.isfinite(values)]
    low = min(0.0, float(values.min())) if values.size else 0.0
    rho = sc.clearance
    top = max(sc.cones.height + rho, low + 1.0, 2.0 * rho)
    span = top - low
    return low - 0.06 * span, top + 0.04 * span


def _draw_clearance(
    ax: Any, result: SimulationResult, ylim: tuple[float, float], t_end: float
) -> list[Any]:
    """Clearance over time on ``ax`` (y range ``ylim``, m; x from 0 to ``t_end``, s);
    returns the legend entries."""
    tr, s = result.trajectory, result.summary
    t = tr["t"]
    modes = _mode_bands(ax, t, tr["mode"])
    ax.plot(t, tr["clearance"], color="k", lw=1.2, label="to mesh surface (FCL)", zorder=3)
    ax.plot(t, tr["sphere_clearance"], color="0.35", lw=0.8, ls="--",
            label="to covering spheres", zorder=3)  # fmt: skip
    ax.axhline(0.0, color=_COLLISION, lw=1.0, label="contact (0 m)", zorder=2)
    rho = s.get("clearance_m")
    if rho is not None:
        ax.axhline(rho, color="tab:blue", lw=0.9, ls="-.", zorder=2,
                   label=f"perception clearance ρ = {rho:g} m")  # fmt: skip
    finite = np.isfinite(tr["clearance"])
    if finite.any():
        i = int(np.argmin(np.where(finite, tr["clearance"], np.inf)))
        c = float(tr["clearance"][i])
        ax.scatter([t[i]], [c], s=22, color=_COLLISION if c <= 0 else "k", zorder=5)
        name = (
            result.scenario.obstacles[int(tr["nearest"][i])].name if tr["nearest"][i] >= 0 else ""
        )
        _label(ax, (t[i], c), f"min {c:+.3f} m at {t[i]:.1f} s ({name})", xytext=(6, 6),
               textcoords="offset points")  # fmt: skip
    ax.set_ylim(*ylim)
    if np.nanmax(np.where(finite, tr["clearance"], -np.inf), initial=-np.inf) > ylim[1]:
        ax.annotate(f"cut above {ylim[1]:.2f} m (beyond the cones' reach h + ρ)", (0.01, 0.97),
                    xycoords="axes fraction", va="top", fontsize=6, color="0.35")  # fmt: skip
    ax.set_xlim(0.0, t_end)
    ax.grid(alpha=0.25, lw=0.5)
    handles, _ = ax.get_legend_handles_labels()
    return handles + [Patch(fc=MODE_COLORS[m], alpha=0.25, label=f"{m} steps")
                      for m in MODE_COLORS if m in modes]  # fmt: skip


# ----------------------------------------------------------------------------- public
def plot_run(result: SimulationResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``top_view.png``, ``side_view.png`` and ``clearance.png`` of one run into
    ``out_dir`` (see the module docstring); returns their paths by name."""
    out = Path(out_dir)
    sc = result.scenario
    flight = _Flight.of(result)
    title = f"{sc.name} — {_title(result)}"
    files: dict[str, Path] = {}
    top, side = _top_view(), _side_view(sc.uav.start, sc.uav.goal)
    for view, note in (
        (top, "obstacles dark where they were at the UAV's closest approach to each"),
        (side, "projected onto the vertical plane through start and goal"),
    ):
        fig, ax = plt.subplots(
            figsize=_figure_size([view], flight, min_aspect=0.3 if view.name == "top" else 0.25)
        )
        tags: list[_Tag] = []
        bounds, handles = _draw_view(ax, flight, view, tags)
        _set_limits(ax, bounds, min_aspect=0.3 if view.name == "top" else 0.0)
        _outside_legend(ax, handles)
        ax.set_title(f"{title}\n({note}; time marks every {flight.mark_step:g} s)", fontsize=8)
        _place_tags(fig, tags)
        files[f"{view.name}_view"] = _save(fig, out / f"{view.name}_view.png")

    fig, ax = plt.subplots(figsize=(9, 3.8))
    t_end = max(float(result.trajectory["t"][-1]), sc.dt)
    handles = _draw_clearance(ax, result, _clearance_range(result), t_end)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance to closest obstacle [m]")
    _outside_legend(ax, handles)
    ax.set_title(title, fontsize=8)
    files["clearance"] = _save(fig, out / "clearance.png")
    return files


def plot_comparison(
    results: Sequence[SimulationResult], out_dir: str | Path, stem: str
) -> dict[str, Path]:
    """One panel per planner on shared axes: ``<stem>_top_view.png`` (paths, obstacles at
    each planner's own closest approaches) and ``<stem>_clearance.png``; each panel titled
    with the planner, its outcome and its time. All ``results`` must fly one scenario."""
    if not results:
        return {}
    out = Path(out_dir)
    sc = results[0].scenario
    t_end = max(float(r.trajectory["t"][-1]) for r in results)
    flights = [_Flight.of(r, time_mark_step(max(t_end, sc.dt))) for r in results]
    n = len(results)
    cols = 1 if n == 1 else 2
    rows = math.ceil(n / cols)
    files: dict[str, Path] = {}

    view = _top_view()
    fig, axes = plt.subplots(
        rows, cols, figsize=_figure_size([view], flights[0], n, min_aspect=0.4), sharex=True,
        sharey=True,
        squeeze=False,
    )  # fmt: skip
    tags: list[_Tag] = []
    drawn = [
        _draw_view(ax, flight, view, tags) for ax, flight in zip(axes.flat, flights, strict=False)
    ]
    for ax, flight in zip(axes.flat, flights, strict=False):
        name = flight.result.summary["planner"]
        ax.set_title(_plain(_title(flight.result)), fontsize=8, color=planner_color(name))
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    bounds = np.stack([b for b, _ in drawn])
    union = np.stack([bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)])
    _set_limits(axes[0, 0], union, min_aspect=0.4)
    legend = {h.get_label(): h for _, handles in drawn for h in handles}
    fig.legend(handles=list(legend.values()), fontsize=7, loc="upper center",
               ncol=min(5, len(legend)), bbox_to_anchor=(0.5, 0.0))  # fmt: skip
    fig.suptitle(
        f"{sc.name}: one panel per planner (obstacles dark at each planner's closest approach "
        f"to them; marks every {flights[0].mark_step:g} s)",
        fontsize=9,
    )
    _place_tags(fig, tags)
    files["top_view"] = _save(fig, out / f"{stem}_top_view.png")

    fig, axes = plt.subplots(n, 1, figsize=(9, 1.0 + 2.2 * n), sharex=True, sharey=True,
                             squeeze=False)  # fmt: skip
    ranges = np.array([_clearance_range(r) for r in results])
    ylim = (float(ranges[:, 0].min()), float(ranges[:, 1].max()))
    legend = {}
    for ax, result in zip(axes.flat, results, strict=True):
        for h in _draw_clearance(ax, result, ylim, max(t_end, sc.dt)):
            legend[h.get_label()] = h
        ax.set_title(_plain(_title(result)), fontsize=8,
                     color=planner_color(result.summary["planner"]))  # fmt: skip
        ax.set_ylabel("[m]")
    axes[-1, 0].set_xlabel("t [s]")
    fig.supylabel("clearance to the closest obstacle (UAV sphere to surface)", fontsize=8)
    _outside_legend(axes[0, 0], list(legend.values()))
    fig.suptitle(f"{sc.name}: clearance to the closest obstacle", fontsize=9)
    files["clearance"] = _save(fig, out / f"{stem}_clearance.png")
    return files


def plot_accuracy_vs_noise(summary: Sequence[Any], path: str | Path) -> Path | None:
    """False-free rate, precision and direction error against the noise scale, one line
    per preprocessing, one column per sensor model with axial noise (the accuracy report's
    headline figure; ``summary`` is :func:`vcnav_perception.evaluation.accuracy.summarise`'s
    output).
    False-free rates carry +-1 binomial standard error bars; lines are shifted sideways a
    little so that equal ones stay visible. Returns ``None`` when no sensor was run at
    several noise scales."""
    noisy = [s for s in summary if s["noise_scale"] is not None]
    sensors = [
        name
        for name in dict.fromkeys(s["sensor"] for s in noisy)
        if len({s["noise_scale"] for s in noisy if s["sensor"] == name}) > 1
    ]
    if not sensors:
        return None
    filters = list(dict.fromkeys(s["filter"] for s in noisy))
    colors = plt.get_cmap("tab10")
    markers = "osD^vP*X"
    fig, axes = plt.subplots(
        3, len(sensors), figsize=(3.4 * len(sensors) + 1.2, 7.4), squeeze=False, sharex="col"
    )
    for col, sensor in enumerate(sensors):
        span = max(s["noise_scale"] for s in noisy if s["sensor"] == sensor) or 1.0
        for i, name in enumerate(filters):
            rows = sorted(
                (s for s in noisy if s["sensor"] == sensor and s["filter"] == name),
                key=lambda s: s["noise_scale"],
            )
            shift = 0.012 * span * (i - (len(filters) - 1) / 2)
            x = [s["noise_scale"] + shift for s in rows]
            rate = np.array([s["false_free_rate"] for s in rows])
            free = np.array([s["fn"] + s["tn"] for s in rows], dtype=float)
            se = np.sqrt(rate * (1 - rate) / np.maximum(free, 1.0))
            style = {
                "color": colors(i % 10),
                "marker": markers[i % len(markers)],
                "ms": 3.5,
                "lw": 1.1,
                "label": name,
            }
            axes[0, col].errorbar(x, 100.0 * rate, yerr=100.0 * se, capsize=2, **style)
            axes[1, col].plot(x, [s["precision"] for s in rows], **style)
            axes[2, col].plot(x, [s["direction_error_deg"] for s in rows], **style)
        axes[0, col].set_title(sensor, fontsize=9)
        axes[0, col].set_ylim(bottom=0.0)
        axes[2, col].set_ylim(bottom=0.0)
        axes[2, col].set_xlabel("axial noise, x the published sigma(z)")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("false-free rate [%]")
    axes[1, 0].set_ylabel("precision")
    axes[2, 0].set_ylabel("direction error [deg]")
    axes[0, -1].legend(fontsize=7, title="preprocessing", title_fontsize=7)
    fig.suptitle("Vision-cone perception through a degraded depth camera", fontsize=10)
    fig.text(
        0.5,
        -0.01,
        "false-free rate: of the boundaries reported free, the share really blocked (bars: "
        "+-1 binomial s.e.); precision: of those reported blocked, the share really blocked; "
        "direction error: chosen vs true a_opt, frames where the reference avoids",
        ha="center",
        va="top",
        fontsize=7,
    )
    return _save(fig, Path(path))


def plot_accuracy_per_frame(rows: Sequence[Any], path: str | Path) -> Path | None:
    """Per-frame strip of a sequence: false-free rate per preprocessing (the first sensor
    configuration) above the reference's coverage of each frame (``rows``: the cells of
    ``accuracy.csv``). Returns ``None`` without rows."""
    if not rows:
        return None
    first = (rows[0]["sensor"], rows[0]["noise_scale"])
    mine = [r for r in rows if (r["sensor"], r["noise_scale"]) == first]
    filters = list(dict.fromkeys(r["filter"] for r in mine))
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(8, 4.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    for name in filters:
        part = sorted((r for r in mine if r["filter"] == name), key=lambda r: int(r["frame"]))
        frames = [int(r["frame"]) for r in part]
        rate = [100.0 * float(r["false_free_rate"] or "nan") for r in part]
        top.plot(frames, rate, marker="o", ms=3, lw=1.0, label=name)
    part = sorted((r for r in mine if r["filter"] == filters[0]), key=lambda r: int(r["frame"]))
    frames = [int(r["frame"]) for r in part]
    bottom.bar(
        frames, [100.0 * float(r["coverage"]) for r in part], color="0.6", label="boundaries"
    )
    bottom.plot(frames, [100.0 * float(r["pixel_coverage"]) for r in part], "k.", label="pixels")
    top.set_ylabel("false-free rate [%]")
    top.set_title(f"per frame: sensor {first[0]} against the TSDF reference", fontsize=9)
    top.legend(fontsize=7, title="preprocessing", title_fontsize=7)
    top.grid(alpha=0.3)
    bottom.set_ylabel("covered [%]")
    bottom.set_xlabel("frame")
    bottom.set_ylim(0, 105)
    bottom.legend(fontsize=7)
    return _save(fig, Path(path))


def plot_free_fraction(
    x: np.ndarray,
    fractions: np.ndarray,
    modes: Sequence[str],
    half_angles_deg: Sequence[float],
    path: str | Path,
    *,
    xlabel: str = "time [s]",
) -> Path:
    """Free share of each cone's boundaries over a sequence, and each frame's mode.

    Parameters
    ----------
    x : (F,) float
        Frame times (s) or indices.
    fractions : (F, N) float
        Share of free boundaries per frame and cone (``nan``: no scan).
    modes : (F,) str
        ``avoidance``, ``destination``, ``fallback`` or ``invalid``.
    half_angles_deg : (N,) float
        The cones' half-angles, for the legend.
    path : str or Path
        The PNG to write.
    """
    fig = free_fraction_figure(x, fractions, modes, half_angles_deg, xlabel=xlabel)
    return _save(fig, Path(path))


def free_fraction_figure(
    x: np.ndarray,
    fractions: np.ndarray,
    modes: Sequence[str],
    half_angles_deg: Sequence[float],
    *,
    xlabel: str = "time [s]",
) -> Any:
    """The figure of :func:`plot_free_fraction` (the parameters are its own). The cones'
    legend sits right of the axes, so no line (all at 0 when every frame is blocked, all
    at 1 when every one is free) runs under it."""
    fig, (ax, strip) = plt.subplots(
        2, 1, figsize=(10.5, 4.2), sharex=True, gridspec_kw={"height_ratios": [5, 1]}
    )
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(half_angles_deg)))
    for c, theta in enumerate(half_angles_deg):
        ax.plot(x, fractions[:, c], color=colours[c], lw=1.4, label=f"cone {c} ({theta:g}°)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("free boundaries")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    modes_arr = np.asarray(modes)
    for mode in ("avoidance", "destination", "fallback", "invalid"):
        hit = modes_arr == mode
        if np.any(hit):
            strip.scatter(x[hit], np.zeros(int(hit.sum())), marker="|", s=200,
                          color=MODE_COLORS[mode], label=f"{mode} ({int(hit.sum())})")  # fmt: skip
    strip.set_yticks([])
    strip.set_xlabel(xlabel)
    strip.legend(loc="upper center", bbox_to_anchor=(0.5, -0.9), ncol=4, fontsize=8, frameon=False)
    ax.set_title("free share of each cone's boundaries, and the mode of each frame")
    return fig
