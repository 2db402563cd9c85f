"""Measurements of the obstacle tracker (issue 9): segmentation quality and cost, and
tracking quality and the agreement of the predictive test on tracks with the same test on
the simulator's true motion. Printed, never asserted (the tests assert correctness on
smaller cases). What ``prediction: tracked`` costs per step is ``vcnav bench step``
(:mod:`vcnav_perception.bench.step`); what it achieves in closed loop is ``vcnav run crossing``.

    python -m vcnav_perception.bench.tracking segmentation [SCENARIO ...]
    python -m vcnav_perception.bench.tracking run [SCENARIO ...] [--planner vcone]
    python -m vcnav_perception.bench.tracking clutter [SCENARIO ...] [--planner P,...]
        [--sensor S,...] [--workers N] [--log FILE.jsonl [--resume]] [--from-log FILE.jsonl]
    python -m vcnav_perception.bench.tracking consistency [SCENARIO ...] [--planner P]
        [--sensor S,...] [--workers N]

(no scenario: the crossing family, ``data/scenarios/crossing/``).

``segmentation``
    flies each scenario with ``vcone`` on ``depth`` (until its first collision) and, on
    every 5th frame, compares both segmentations (``image``, ``dbscan``) with the true
    obstacle of every decimated pixel (each obstacle rendered alone): a visible obstacle is
    *found* when one cluster holds at least 80 % of its pixels and at least 80 % of that
    cluster's pixels are its own; *merged* when its best cluster is less than 80 % its own;
    *split* otherwise. Times are medians of the whole detection per frame.
``run``
    flies each scenario (until its first collision) with the tracker fed every depth frame
    beside the flight (the flight itself is not changed), and reports
    :class:`~vcnav_perception.prediction.tracking.TrackingMetrics` and the agreement of the
    predictive
    cone test on tracks with the same test on the simulator's true motion (restricted to
    obstacles that were in view within the tracker's ``persist_time``).

``clutter``
    (no scenario: the cluttered family, ``data/scenarios/clutter/``) flies each scenario
    closed loop with ``prediction: tracked`` (``--prediction``) through each sensor model
    (default ``d435`` and ``d435+dropout:0.02``) with each planner (default ``vcone``,
    ``vcone-modified``), each flight until its first collision, and prints one row per
    flight and one per planner and sensor: flights reached without collision, centre and
    velocity errors pooled over every match (median, p95), the share of (frame, mover in
    view) pairs with a matched moving track (in view: measured in the frame, not hidden
    behind something nearer, :func:`~vcnav_perception.prediction.tracking.spheres_measured`),
    misses (and those on the first ``confirm_hits - 1`` frames of a mover's spell in view,
    which no tracker that confirms after ``confirm_hits`` views can report, with the share
    tracked without them: :class:`~vcnav_perception.prediction.tracking.TrackEvaluator`),
    false tracks (ids and frames; a track on static structure is one), ID switches
    and runs the tracker itself reported degraded
    (:class:`~vcnav_perception.prediction.tracking.TrackerHealth`).

``consistency``
    (no scenario: the crossing family; ``--sensor`` a list, ``none`` for the ideal camera)
    flies each scenario closed loop with ``prediction: tracked`` and the current settings,
    keeps its frames, and replays them through a tracker with the noise settings from before
    issue 20's item 6 (``old``: ``measurement_std`` 0.1 m, no range or shape term,
    ``accel_psd`` 0.01), one with the current ones without the shape term of the
    measurement variance (``no shape``: ``elongation_std`` 0) and one
    with the current ones (``new``): per flight and per sensor, the share of
    the per-axis errors of the moving tracks matched to moving obstacles within 1 and 2 of
    the filter's sigmas (68.3 % and 95.4 % when consistent), their mean square over sigma
    squared (1 when consistent), and the whole views' centre error per axis (68th
    percentile) by range band, which the measurement-noise model follows.

Measured segmentation (2026-12-15, on the 48 crossing scenarios plus ``fig09_moving``,
``fig10_crowd_a``, ``fig11_crowd_b``, ``fig12_crowd_c``, ``fig12_crowd_d``,
``fig13_multi_crowd``, ``single_crossing``; 1894 obstacle views; the 2-core machine was
shared, so the times are inflated alike):

=============  =======  ========  =======  ===================
segmentation   found    merged    split    detection median
=============  =======  ========  =======  ===================
image          98.5 %   1.5 %     0.0 %    1.7 ms
dbscan         99.6 %   0.3 %     0.05 %   6.4 ms
=============  =======  ========  =======  ===================

``image`` is the default: both find nearly every obstacle whole; DBSCAN separates a few more
obstacles that touch in the image at similar depths, at four times the cost, which the
issue's step budget (tracking at most 0.3 of a depth step) cannot pay.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._shared.resources import resolve_all
from ..batch.executor import run_tasks
from ..camera.frames import DepthFrame
from ..camera.rendering import DepthRenderer
from ..camera.sensors import parse_sensor
from ..prediction.moving_spheres import blocked_boundaries, oracle_spheres, spheres_from_tracks
from ..prediction.tracking import (
    SEGMENTATIONS,
    Tracker,
    TrackerConfig,
    TrackEvaluator,
    detect_obstacles,
    spheres_in_view,
    spheres_measured,
)
from ..scenario import Scenario, load_scenario
from ..simulation import Simulation, StepRecord
from ..vision.cones import cone_frame
from ..world.obstacles import ObstacleSet, Static

__all__ = [
    "TrackingProbe",
    "consistency_rows",
    "main",
    "measure_segmentation",
    "measure_tracking",
]

#: Share of an obstacle's pixels, and of its cluster's pixels, for it to count as found.
FOUND_SHARE = 0.8


def _until_collision(scenario: Scenario) -> Scenario:
    return dataclasses.replace(
        scenario, termination=dataclasses.replace(scenario.termination, stop_on_collision=True)
    )


def _fly(scenario: Scenario, planner: str, probe: Any) -> None:
    """Fly ``scenario`` with ``depth`` perception, ``probe`` observing every step (it gets
    the perception as ``probe.sense`` first, for its timings and range limits)."""
    log = logging.getLogger("vcnav")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        sim = Simulation(_until_collision(scenario), planner, "depth")
        probe.sense = sim.perception
        sim.run(on_step=probe)
    finally:
        log.setLevel(level)


# --------------------------------------------------------------------------- segmentation
def _truth_labels(
    renderers: list[DepthRenderer],
    depth: np.ndarray,
    pose: np.ndarray,
    t: float,
    cfg: TrackerConfig,
) -> np.ndarray:
    """Index of the obstacle seen at every decimated pixel the tracker uses (``-1``: none)."""
    s = cfg.stride
    alone = np.stack([r.render(pose, t)[::s, ::s] for r in renderers])
    combined = depth[::s, ::s]
    best = np.argmin(alone, axis=0)
    hit = (combined >= cfg.min_range) & (combined <= cfg.max_range)
    hit &= np.isclose(np.min(alone, axis=0), combined, atol=1e-4)
    return np.where(hit, best, -1)


def _score(labels: np.ndarray, truth: np.ndarray, min_points: int) -> dict[str, int]:
    found = merged = split = 0
    for j in np.unique(truth[truth >= 0]):
        own = truth == j
        if own.sum() < min_points:
            continue
        clusters, counts = np.unique(labels[own & (labels >= 0)], return_counts=True)
        if len(clusters) == 0:
            split += 1
            continue
        best = clusters[np.argmax(counts)]
        share_of_object = counts.max() / own.sum()
        share_of_cluster = counts.max() / np.count_nonzero(labels == best)
        if share_of_cluster < FOUND_SHARE:
            merged += 1
        elif share_of_object < FOUND_SHARE:
            split += 1
        else:
            found += 1
    return {"found": found, "merged": merged, "split": split}


class _SegmentationProbe:
    """``on_step`` observer scoring every segmentation on every ``every``-th depth frame."""

    def __init__(self, scenario: Scenario, every: int):
        camera = scenario.camera.camera
        self.renderers = [DepthRenderer(ObstacleSet([o]), camera) for o in scenario.obstacles]
        self.every = every
        self.configs = {s: TrackerConfig(segmentation=s) for s in SEGMENTATIONS}
        self.counts = {s: {"found": 0, "merged": 0, "split": 0} for s in SEGMENTATIONS}
        self.times: dict[str, list[float]] = {s: [] for s in SEGMENTATIONS}

    def __call__(self, record: StepRecord) -> None:
        if record.scan is None or record.index % self.every:
            return
        frame = record.frame
        if frame is None or frame.depth is None or frame.T_world_cam is None:
            return
        depth, pose = frame.depth, frame.T_world_cam
        truth = _truth_labels(self.renderers, depth, pose, record.time, self.configs["image"])
        for name, cfg in self.configs.items():
            t0 = time.perf_counter()
            det = detect_obstacles(depth, frame.camera, pose, record.time, cfg)
            self.times[name].append(time.perf_counter() - t0)
            for key, value in _score(det.labels, truth, cfg.min_cluster_points).items():
                self.counts[name][key] += value


def measure_segmentation(
    scenarios: Sequence[Scenario], planner: str = "vcone", every: int = 5
) -> list[dict[str, Any]]:
    """Both segmentations against per-pixel truth on the depth frames of closed-loop runs
    (module docstring): one row per segmentation, percentages of obstacle views."""
    probes = []
    for scenario in scenarios:
        probes.append(_SegmentationProbe(scenario, every))
        _fly(scenario, planner, probes[-1])
        probes[-1].renderers = []  # the counts are kept, the scenes released
    rows = []
    for name in SEGMENTATIONS:
        counts = {k: sum(p.counts[name][k] for p in probes) for k in ("found", "merged", "split")}
        n = max(sum(counts.values()), 1)
        times = [x for p in probes for x in p.times[name]]
        rows.append(
            {
                "segmentation": name,
                "obstacle views": sum(counts.values()),
                **{f"{k} %": 100.0 * v / n for k, v in counts.items()},
                "median ms": 1e3 * float(np.median(times)) if times else float("nan"),
            }
        )
    return rows


# --------------------------------------------------------------------------- tracking
class TrackingProbe:
    """An ``on_step`` observer that runs the tracker beside a simulation with ``depth``
    perception and measures it (the simulation itself is not changed).

    Parameters
    ----------
    scenario : Scenario
    config : TrackerConfig, optional
        Default: :class:`TrackerConfig` with ``max_speed = scenario.v_obs``.
    n_sigma : float
        Uncertainty inflation of the predicted extents (:func:`spheres_from_tracks`).
    """

    def __init__(
        self, scenario: Scenario, config: TrackerConfig | None = None, n_sigma: float = 2.0
    ):
        self.scenario = scenario
        self.config = config or TrackerConfig(max_speed=scenario.v_obs)
        self.n_sigma = n_sigma
        self.tracker = Tracker(self.config)
        self.sense: Any = None  # the flight's depth perception, set by _fly
        self.evaluator = TrackEvaluator(entry_frames=self.config.confirm_hits - 1)
        self.last_in_view = np.full(len(scenario.obstacles), -np.inf)
        self.boundaries = 0
        self.agree = 0
        self.tracked_only = 0
        self.oracle_only = 0

    def __call__(self, record: StepRecord) -> None:
        image = record.frame
        if record.scan is None or image is None or image.depth is None:
            return
        if image.T_world_cam is None:
            return
        sc, obstacles, t = self.scenario, self.scenario.obstacles, record.time
        pose, camera = image.T_world_cam, image.camera
        tracks = self.tracker.update(DepthFrame(image.depth, camera, pose, t))
        state = record.state
        frame = cone_frame(state.heading)
        speed = sc.uav.v_avoid
        predicted = spheres_from_tracks(tracks, t, n_sigma=self.n_sigma)
        tracked = blocked_boundaries(
            sc.cones, frame, state.position, speed, predicted, sc.clearance
        )
        centers, radii = obstacles.sphere_centers(t), obstacles.radii
        visible = spheres_in_view(centers, radii, camera, pose, self.config.max_range)
        self.last_in_view[visible] = t
        moving = np.array([not isinstance(o.motion, Static) for o in obstacles], dtype=bool)
        measured = spheres_measured(
            image.depth, camera, pose, centers, radii, self.config.max_range
        )
        self.evaluator.update(
            tracks, centers, obstacles.velocities(t), radii, measured, moving=moving
        )
        known = np.flatnonzero(t - self.last_in_view <= self.config.persist_time)
        oracle = oracle_spheres(
            ObstacleSet([obstacles[int(j)] for j in known]), t, sc.cones.max_length / speed
        )
        truth = blocked_boundaries(sc.cones, frame, state.position, speed, oracle, sc.clearance)
        self.boundaries += truth.size
        self.agree += int(np.count_nonzero(truth == tracked))
        self.tracked_only += int(np.count_nonzero(tracked & ~truth))
        self.oracle_only += int(np.count_nonzero(truth & ~tracked))

    def report(self) -> dict[str, Any]:
        """Metrics and agreement (fractions of boundaries)."""
        n = max(self.boundaries, 1)
        return {
            "scenario": self.scenario.name,
            **self.evaluator.metrics().as_dict(),
            "agreement": self.agree / n,
            "tracked_only": self.tracked_only / n,
            "oracle_only": self.oracle_only / n,
        }


def measure_tracking(
    scenarios: Sequence[Scenario], planner: str = "vcone", config: TrackerConfig | None = None
) -> list[dict[str, Any]]:
    """:class:`TrackingProbe` reports of closed-loop runs (each until its first collision)."""
    rows = []
    for scenario in scenarios:
        probe = TrackingProbe(scenario, config)
        _fly(scenario, planner, probe)
        rows.append(probe.report())
    return rows


# --------------------------------------------------------------------------- clutter
#: What ``clutter`` flies by default.
CLUTTER_SENSORS: tuple[str, ...] = ("d435", "d435+dropout:0.02")
CLUTTER_PLANNERS: tuple[str, ...] = ("vcone", "vcone-modified")


def _clutter_flight(task: tuple[str | Path, str, str, str]) -> dict[str, Any]:
    """One closed-loop flight ``(scenario path, planner, sensor, prediction)`` with the
    tracker's scores, errors and health (a task for :func:`~.executor.run_tasks`)."""
    path, planner, sensor, prediction = task
    sc = load_scenario(path).with_overrides(perception="depth", prediction=prediction)
    camera = dataclasses.replace(sc.camera, sensor=parse_sensor(sensor, field="--sensor"))
    sc = _until_collision(dataclasses.replace(sc, camera=camera))
    log = logging.getLogger("vcnav")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        sim = Simulation(sc, planner, "depth")
        t0 = time.perf_counter()
        summary = sim.run().summary
        wall = time.perf_counter() - t0
    finally:
        log.setLevel(level)
    ev = sim.track_evaluator
    return {
        "file": str(path),
        "scenario": sc.name,
        "planner": planner,
        "sensor": sensor,
        "prediction": prediction,
        "outcome": summary["outcome"],
        "safe": bool(summary["reached"] and not summary["collided"]),
        "time_to_goal_s": summary["time_to_goal_s"],
        "tracking": summary.get("tracking"),
        "health": summary.get("tracker_health"),
        "position_errors": [] if ev is None else list(ev.position_errors),
        "velocity_errors": [] if ev is None else list(ev.velocity_errors),
        "wall_s": wall,
    }


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 3) if values else None


def clutter_rows(
    paths: Sequence[str | Path],
    planners: Sequence[str] = CLUTTER_PLANNERS,
    sensors: Sequence[str] = CLUTTER_SENSORS,
    *,
    prediction: str = "tracked",
    workers: int = 1,
    log_path: str | Path | None = None,
    resume: bool = False,
    flights: Sequence[dict[str, Any]] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Fly every scenario with every planner through every sensor (module docstring,
    ``clutter``; each flight until its first collision): per-flight rows and one summary
    row per (planner, sensor), in task order (planner, scenario, sensor).

    ``log_path``: each finished flight is appended there as a JSON line, as it finishes;
    with ``resume`` the flights already in it (same file, planner, sensor and prediction)
    are read back and not flown again. ``flights``: such lines, tabulated without flying.
    """
    import json

    if flights is None:
        tasks = [(str(p), pl, se, prediction) for pl in planners for p in paths for se in sensors]
        finished: dict[tuple[str, str, str, str], dict[str, Any]] = {}
        if resume and log_path is not None and Path(log_path).exists():
            for line in Path(log_path).read_text(encoding="utf-8").splitlines():
                if line.strip():
                    f = json.loads(line)
                    key = (f.get("file"), f["planner"], f["sensor"], f.get("prediction"))
                    finished[key] = f
        todo = [t for t in tasks if t not in finished]
        if finished:
            print(f"resuming: {len(tasks) - len(todo)} of {len(tasks)} flights already in "
                  f"{log_path}", file=sys.stderr, flush=True)  # fmt: skip
        for i, result, error in run_tasks(_clutter_flight, todo, workers=workers):
            if error is not None:
                raise RuntimeError(f"{todo[i]}: {error}")
            finished[todo[i]] = result
            if log_path is not None:
                with open(log_path, "a", encoding="utf-8") as out:
                    out.write(json.dumps(result) + "\n")
            print(f"{todo[i][0]} {todo[i][1]} {todo[i][2]}: {result['outcome']}",
                  file=sys.stderr, flush=True)  # fmt: skip
        done = [finished[t] for t in tasks]
    else:
        done = list(flights)
        planners = list(dict.fromkeys(f["planner"] for f in done))
        sensors = list(dict.fromkeys(f["sensor"] for f in done))
    rows = []
    for f in done:
        m = f["tracking"] or {}
        h = f["health"] or {}
        rows.append(
            {
                "scenario": f["scenario"],
                "planner": f["planner"],
                "sensor": f["sensor"],
                "outcome": f["outcome"],
                "centre med": m.get("position_error_median"),
                "vel med": m.get("velocity_error_median"),
                "tracked in view": m.get("tracked_in_view_share"),
                "after entry": m.get("tracked_after_entry_share"),
                "false ids": m.get("false_track_ids"),
                "switches": m.get("id_switches"),
                "degraded": h.get("degraded"),
            }
        )
    summary = []
    for se in sensors:
        for pl in planners:
            group = [f for f in done if f["planner"] == pl and f["sensor"] == se]
            pos = [x for f in group for x in f["position_errors"]]
            vel = [x for f in group for x in f["velocity_errors"]]
            metrics = [f["tracking"] or {} for f in group]
            in_view = sum(m.get("in_view", 0) for m in metrics)
            tracked = sum(
                (m.get("tracked_in_view_share") or 0.0) * m.get("in_view", 0) for m in metrics
            )
            missed = sum(m.get("missed", 0) for m in metrics)
            on_entry = sum(m.get("missed_on_entry", 0) for m in metrics)
            after = in_view - sum(m.get("in_view_on_entry", 0) for m in metrics)
            summary.append(
                {
                    "planner": pl,
                    "sensor": se,
                    "safe": f"{sum(f['safe'] for f in group)}/{len(group)}",
                    "centre med": _pct(pos, 50),
                    "centre p95": _pct(pos, 95),
                    "vel med": _pct(vel, 50),
                    "vel p95": _pct(vel, 95),
                    "tracked in view": round(tracked / in_view, 3) if in_view else None,
                    "missed": sum(m.get("missed", 0) for m in metrics),
                    "missed on entry": sum(m.get("missed_on_entry", 0) for m in metrics),
                    "tracked after entry": (
                        round(1.0 - (missed - on_entry) / after, 3) if after > 0 else None
                    ),
                    "false ids": sum(m.get("false_track_ids", 0) for m in metrics),
                    "false frames": sum(m.get("false_tracks", 0) for m in metrics),
                    "switches": sum(m.get("id_switches", 0) for m in metrics),
                    "degraded runs": sum(bool((f["health"] or {}).get("degraded")) for f in group),
                }
            )
    return rows, summary


# --------------------------------------------------------------------------- consistency
#: Noise settings of the tracker before issue 20's item 6 (``consistency`` replays them).
OLD_NOISE: dict[str, float] = {
    "measurement_std": 0.1,
    "measurement_std_per_m2": 0.0,
    "accel_psd": 0.01,
    "elongation_std": 0.0,
}
#: The current settings without the shape term of the measurement variance (the settings
#: between issue 20's item 6 and the held-out ring collision; ``consistency`` replays them).
NO_SHAPE_TERMS: dict[str, float] = {"elongation_std": 0.0}
#: The replays of ``consistency``, in table order.
NOISE_SETTINGS: tuple[str, ...] = ("old", "no shape", "new")


class _FrameRecorder:
    """Keeps every frame of a flight with the truth at its time, for offline replays."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.frames: list[tuple[DepthFrame, np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, record: StepRecord) -> None:
        image = record.frame
        if image is None or image.depth is None or image.T_world_cam is None:
            return
        obstacles, t = self.scenario.obstacles, record.time
        frame = DepthFrame(np.array(image.depth, copy=True), image.camera, image.T_world_cam, t)
        self.frames.append(
            (frame, obstacles.sphere_centers(t), obstacles.velocities(t), obstacles.radii)
        )


def _normalised_errors(
    config: TrackerConfig,
    frames: Sequence[tuple[DepthFrame, np.ndarray, np.ndarray, np.ndarray]],
    moving: np.ndarray,
    match_distance: float = 0.5,
) -> dict[str, list[float]]:
    """Replay ``frames`` through a tracker with ``config``: per-axis errors of the reported
    (moving) tracks matched to moving obstacles over their 1-sigma, and each whole view's
    centre error with its range (for the measurement-noise model)."""
    tracker = Tracker(config)
    out: dict[str, list[float]] = {"pos": [], "vel": [], "meas": [], "range": []}
    for frame, centers, velocities, radii in frames:
        tracks = tracker.update(frame)
        c, v, r = centers[moving], velocities[moving], radii[moving]
        det = tracker.detections
        if det is not None and len(det) and len(c):
            whole = ~det.surface & ~det.truncated
            gap = np.linalg.norm(det.centers[whole, None, :] - c[None, :, :], axis=2)
            if gap.size:
                rows, cols = linear_sum_assignment(gap)
                ok = gap[rows, cols] <= 0.5 * r[cols]
                cam = frame.T_world_cam[:3, 3]  # type: ignore[index]
                for i, j in zip(rows[ok], cols[ok], strict=True):
                    out["meas"].extend((det.centers[whole][i] - c[j]).tolist())
                    out["range"].extend([float(np.linalg.norm(c[j] - cam))] * 3)
        rep = np.flatnonzero(tracks.reported)
        if len(rep) == 0 or len(c) == 0:
            continue
        dist = np.linalg.norm(tracks.positions[rep, None, :] - c[None, :, :], axis=2)
        gate = match_distance + r[None, :]
        rows, cols = linear_sum_assignment(np.where(dist <= gate, dist, 1e6))
        ok = dist[rows, cols] <= gate[0, cols]
        rows, cols = rep[rows[ok]], cols[ok]
        sp, sv = tracks.position_std[rows, None], tracks.velocity_std[rows, None]
        out["pos"].extend(((tracks.positions[rows] - c[cols]) / sp).ravel().tolist())
        out["vel"].extend(((tracks.velocities[rows] - v[cols]) / sv).ravel().tolist())
    return out


def _consistency_flight(task: tuple[str | Path, str, str]) -> list[dict[str, Any]]:
    """One closed-loop tracked flight ``(scenario, planner, sensor)`` (current settings),
    its frames replayed with each of :data:`NOISE_SETTINGS`."""
    path, planner, sensor = task
    sc = load_scenario(path).with_overrides(perception="depth", prediction="tracked")
    if sensor != "none":
        camera = dataclasses.replace(sc.camera, sensor=parse_sensor(sensor, field="--sensor"))
        sc = dataclasses.replace(sc, camera=camera)
    recorder = _FrameRecorder(sc)
    log = logging.getLogger("vcnav")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        sim = Simulation(_until_collision(sc), planner, "depth")
        config = sim.perception.source.tracker.config  # type: ignore[union-attr]
        sim.run(on_step=recorder)
    finally:
        log.setLevel(level)
    moving = np.array([not isinstance(o.motion, Static) for o in sc.obstacles], dtype=bool)
    rows = []
    for name, cfg in (
        ("old", dataclasses.replace(config, **OLD_NOISE)),
        ("no shape", dataclasses.replace(config, **NO_SHAPE_TERMS)),
        ("new", config),
    ):
        e = _normalised_errors(cfg, recorder.frames, moving)
        rows.append({"file": str(path), "scenario": sc.name, "planner": planner,
                     "sensor": sensor, "noise": name, **e})  # fmt: skip
    return rows


def consistency_rows(
    paths: Sequence[str | Path],
    planner: str = "vcone",
    sensors: Sequence[str] = ("none",),
    *,
    workers: int = 1,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Per (flight, noise settings) and per (sensor, noise settings): the share of per-axis
    errors within 1 and 2 sigma (68.3 % and 95.4 % for a consistent filter), the mean
    normalised estimation error squared per axis (1 when consistent), and the measured
    whole-view centre error per axis (median of ``|e|``, and its 68th percentile by range
    band) behind the measurement-noise model."""
    tasks = [(str(p), planner, se) for p in paths for se in sensors]
    done: list[dict[str, Any]] = []
    for i, result, error in run_tasks(_consistency_flight, tasks, workers=workers):
        if error is not None:
            raise RuntimeError(f"{tasks[i]}: {error}")
        done.extend(result)
        print(f"{tasks[i][0]} {tasks[i][2]}: replayed", file=sys.stderr, flush=True)

    def stats(group: list[dict[str, Any]]) -> dict[str, Any]:
        row: dict[str, Any] = {}
        for key in ("pos", "vel"):
            x = np.abs(np.concatenate([np.asarray(g[key], float) for g in group]))
            row[f"{key} n"] = int(x.size)
            row[f"{key} <=1s"] = round(float(np.mean(x <= 1.0)), 3) if x.size else None
            row[f"{key} <=2s"] = round(float(np.mean(x <= 2.0)), 3) if x.size else None
            row[f"{key} NEES/axis"] = round(float(np.mean(x**2)), 2) if x.size else None
        return row

    rows = [
        {"scenario": d["scenario"], "sensor": d["sensor"], "noise": d["noise"], **stats([d])}
        for d in done
    ]
    summary = []
    for se in sensors:
        for name in NOISE_SETTINGS:
            group = [d for d in done if d["sensor"] == se and d["noise"] == name]
            if not group:
                continue
            meas = np.abs(np.concatenate([np.asarray(g["meas"], float) for g in group]))
            rng = np.concatenate([np.asarray(g["range"], float) for g in group])
            bands = {}
            for lo, hi in ((0, 3), (3, 5), (5, 7), (7, 12)):
                sel = (rng >= lo) & (rng < hi)
                bands[f"meas p68 {lo}-{hi} m"] = _pct(list(meas[sel]), 68.3)
            summary.append({"sensor": se, "noise": name, **stats(group), **bands})
    return rows, summary


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """Rows of one mapping each as a Markdown table (floats to 3 decimals, ``None`` as ``-``)."""
    if not rows:
        return ""
    keys = list(rows[0])

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.3f}"
        return "-" if v is None else str(v)

    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(cell(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vcnav_perception.bench.tracking")
    parser.add_argument("what", choices=("segmentation", "run", "clutter", "consistency"))
    parser.add_argument("scenarios", nargs="*", help="scenario files or built-in names")
    parser.add_argument("--planner", default=None, help="who flies (clutter: a list)")
    parser.add_argument("--sensor", default=",".join(CLUTTER_SENSORS), help="clutter: a list")
    parser.add_argument("--prediction", default="tracked", help="clutter: none|oracle|tracked")
    parser.add_argument("--workers", type=int, default=1, help="clutter: processes")
    parser.add_argument("--log", default=None, help="clutter: append each flight to this JSONL")
    parser.add_argument("--from-log", default=None, help="clutter: tabulate a --log file")
    parser.add_argument(
        "--resume", action="store_true", help="clutter: fly only what --log does not hold yet"
    )
    args = parser.parse_args(argv)
    if args.what == "consistency":
        paths = args.scenarios or resolve_all("scenario", "crossing/*")
        rows, summary = consistency_rows(
            paths, args.planner or "vcone", args.sensor.split(","), workers=args.workers
        )
        print(markdown_table(rows), end="")
        print()
        print(markdown_table(summary), end="")
        return 0
    if args.what == "clutter":
        import json

        paths = args.scenarios or resolve_all("scenario", "clutter/*")
        planners = args.planner.split(",") if args.planner else list(CLUTTER_PLANNERS)
        flights = None
        if args.from_log:
            with open(args.from_log, encoding="utf-8") as f:
                flights = [json.loads(line) for line in f if line.strip()]
        rows, summary = clutter_rows(
            paths, planners, args.sensor.split(","), prediction=args.prediction,
            workers=args.workers, log_path=args.log, resume=args.resume, flights=flights,
        )  # fmt: skip
        print(markdown_table(rows), end="")
        print()
        print(markdown_table(summary), end="")
        return 0
    args.planner = args.planner or "vcone"
    paths = args.scenarios or resolve_all("scenario", "crossing/*")
    scenarios = [load_scenario(p) for p in paths]
    if args.what == "segmentation":
        print(markdown_table(measure_segmentation(scenarios, args.planner)), end="")
        return 0
    rows = []
    for scenario in scenarios:
        rows.extend(measure_tracking([scenario], args.planner))
        print(f"{scenario.name}: done", file=sys.stderr, flush=True)
    print(markdown_table(rows), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
