"""Closed-loop simulation: perception -> planner -> kinematics, with FCL safety checks.

Each step at time ``t`` with state ``x(t)``:

1. safety check (:class:`~vcnav_perception.world.collision.ClearanceMonitor`): clearance of the
   UAV's covering sphere to every obstacle surface and covering sphere; ``<= 0`` is a
   collision. A *collision event* is an obstacle coming into contact (a run of contact
   steps with one obstacle counts once);
2. termination: goal within tolerance (``reached``), time limit (``timeout``), no progress
   toward the goal (``trapped``, the rule of :class:`~vcnav_perception.scenario.Termination`),
   or the first collision when ``stop_on_collision``;
3. perception (when the planner uses a scan) and covering spheres (when it uses them);
4. the planner's command, constrained and integrated over ``dt`` (eq. 1-7).

The run continues after a collision unless asked to stop (the paper counts collisions).
Outcome: ``collided`` when any collision happened, else ``reached``, ``trapped`` or
``timeout``; ``reached`` is reported separately. The same scenario and seed give the same
summary, the timing fields aside.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._shared.progress import Progress, ProgressMode
from ._shared.timing import timing_ms
from .camera.frames import DepthFrame
from .perception.base import Perception
from .perception.predictive import PredictivePerception, TrackedSource
from .planners.base import Observation, ObstacleSpheres, Planner
from .prediction.moving_spheres import Prediction
from .prediction.tracking import TrackEvaluator, spheres_measured
from .registry import COVERING_SPHERES, build_perception, build_planner, set_render
from .scenario import Scenario
from .vision.scan import ConeScan
from .world.collision import Clearance, ClearanceMonitor
from .world.kinematics import Command, VehicleState, step
from .world.obstacles import Static

__all__ = [
    "TRAJECTORY_COLUMNS",
    "RunMetrics",
    "Simulation",
    "SimulationResult",
    "StepRecord",
    "TerminationRule",
    "build_perception",
    "build_planner",
    "simulate",
]

log = logging.getLogger("vcnav")

FloatArray = NDArray[np.float64]

#: Column order of ``trajectory.csv`` (see :meth:`SimulationResult.trajectory_rows`).
TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "step", "t", "x", "y", "z", "ax", "ay", "az", "speed", "wx", "wy", "wz", "turn_rate",
    "mode", "cone", "clearance_m", "sphere_clearance_m", "nearest_obstacle", "goal_distance_m",
)  # fmt: skip

_PHASES = ("render", "track", "scan", "predict", "select", "control", "clearance")
_PERCEPTION_PHASES = ("render", "track", "scan", "predict")


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One simulated step, as :meth:`Simulation.step` returns it and ``on_step`` observers
    receive it.

    Attributes
    ----------
    index, time : int, float
        Step number and simulated time ``t`` (s) of the state.
    state : VehicleState
        The state at ``t`` (before the command).
    clearance : Clearance
        FCL clearances of ``state``.
    goal_distance : float
        ``|G - P|``, m.
    command : Command or None
        What was applied over ``[t, t + dt)``; ``None`` on the final record (the run ended at
        this state: :attr:`Simulation.end_reason` says why).
    speed : float
        The speed actually applied, m/s.
    turn_rate : (3,) float
        The ``w`` actually applied (after the eq. 4-7 constraints), rad/s.
    scan : ConeScan or None
        What the cones saw, for planners that use a scan.
    frame : DepthFrame or None
        The sensor image behind the scan (camera backends), for recorders and videos.
    prediction : Prediction or None
        What a predictive perception expected of the obstacles at this scan (the extents it
        tested the boundaries against, tracks out of view included), for videos and
        recordings; ``None`` without prediction.
    """

    index: int
    time: float
    state: VehicleState
    clearance: Clearance
    goal_distance: float
    command: Command | None
    speed: float
    turn_rate: FloatArray
    scan: ConeScan | None = None
    frame: DepthFrame | None = None
    prediction: Prediction | None = None


@dataclass(eq=False)
class SimulationResult:
    """A finished run: ``summary`` (the ``summary.json`` dict) and ``trajectory``, arrays
    with one entry per step (the last entry is the final state, with no command)."""

    summary: dict[str, Any]
    trajectory: dict[str, NDArray[Any]]
    scenario: Scenario
    events: list[dict[str, Any]] = field(default_factory=list)

    def trajectory_rows(self) -> list[list[Any]]:
        """Rows for ``trajectory.csv`` in :data:`TRAJECTORY_COLUMNS` order
        (``nearest_obstacle`` by name, empty without obstacles)."""
        tr = self.trajectory
        rows = []
        for i in range(len(tr["t"])):
            p, a, w = tr["position"][i], tr["heading"][i], tr["turn_rate"][i]
            rows.append(
                [
                    i,
                    tr["t"][i],
                    *p,
                    *a,
                    tr["speed"][i],
                    *w,
                    float(np.linalg.norm(w)),
                    tr["mode"][i],
                    int(tr["cone"][i]),
                    tr["clearance"][i],
                    tr["sphere_clearance"][i],
                    self.scenario.obstacles[int(tr["nearest"][i])].name
                    if tr["nearest"][i] >= 0
                    else "",
                    tr["goal_distance"][i],
                ]
            )
        return rows


class TerminationRule:
    """When a run ends (the rule of :class:`~vcnav_perception.scenario.Termination`).

    Checked at every state, in this order: the goal within ``goal_tolerance`` (``reached``);
    a contact when ``stop_on_collision`` (``collided``); the time limit (``timeout``); after the
    first ``trap_window`` seconds, the closest approach to the goal so far improved by less
    than ``trap_progress`` metres over the last ``trap_window`` seconds (``trapped``).
    """

    def __init__(self, scenario: Scenario):
        term = scenario.termination
        self.goal_tolerance = scenario.uav.goal_tolerance
        self.stop_on_collision = term.stop_on_collision
        self.trap_progress = term.trap_progress
        self.max_steps = int(np.ceil(scenario.duration / scenario.dt - 1e-9))
        self.window_steps = max(1, round(term.trap_window / scenario.dt))
        self._closest: list[float] = []  # closest approach to the goal so far, per step

    def check(self, index: int, goal_distance: float, in_contact: bool) -> str | None:
        """The end reason at step ``index`` (called once per step, in order), or ``None``."""
        best = goal_distance if not self._closest else min(self._closest[-1], goal_distance)
        self._closest.append(best)
        if goal_distance <= self.goal_tolerance:
            return "reached"
        if self.stop_on_collision and in_contact:
            return "collided"
        if index >= self.max_steps:
            return "timeout"
        w = self.window_steps
        if index >= w and self._closest[index - w] - best < self.trap_progress:
            return "trapped"
        return None


class RunMetrics:
    """Accumulates a run's trajectory, contact events and timings into the
    :class:`SimulationResult` (``summary.json`` and ``trajectory.csv``)."""

    def __init__(self, scenario: Scenario, planner_name: str):
        self.scenario = scenario
        self.planner_name = planner_name
        self.columns: dict[str, list[Any]] = {k: [] for k in (
            "t", "position", "heading", "speed", "turn_rate", "mode", "cone",
            "clearance", "sphere_clearance", "nearest", "goal_distance")}  # fmt: skip
        self.phases: dict[str, list[float]] = {k: [] for k in _PHASES}
        self.step_seconds: list[float] = []
        self.events: list[dict[str, Any]] = []
        self.collisions = self.collision_steps = self.fallback_steps = 0
        self.reached_at: float | None = None
        self._contact: set[int] = set()

    def contact(self, t: float, clearance: Clearance) -> None:
        """Count collision events: an obstacle coming into contact counts once per contact."""
        for j in sorted(set(clearance.colliding) - self._contact):
            self.collisions += 1
            name = self.scenario.obstacles[j].name
            self.events.append({"t": round(t, 6), "event": "collision", "obstacle": name})
            log.warning(
                "%s [%s]: collision with %s at t = %.1f s",
                self.scenario.name,
                self.planner_name,
                name,
                t,
            )
        self._contact = set(clearance.colliding)
        self.collision_steps += bool(self._contact)

    def add(self, record: StepRecord, phases: dict[str, float], seconds: float | None) -> None:
        """Append one step (``seconds``: its wall time, ``None`` for the final state)."""
        command, c = record.command, self.columns
        if command is not None and command.mode == "fallback":
            self.fallback_steps += 1
            if self.fallback_steps == 1:
                log.warning(
                    "%s [%s]: every cone boundary blocked at t = %.1f s; fallback",
                    self.scenario.name,
                    self.planner_name,
                    record.time,
                )
                self.events.append({"t": round(record.time, 6), "event": "fallback"})
        for phase, value in phases.items():
            self.phases[phase].append(value)
        if seconds is not None:
            self.step_seconds.append(seconds)
        c["t"].append(record.time)
        c["position"].append(record.state.position)
        c["heading"].append(record.state.heading)
        c["speed"].append(record.speed if command is not None else float("nan"))
        c["turn_rate"].append(record.turn_rate)
        c["mode"].append(command.mode if command is not None else "end")
        c["cone"].append(command.cone if command is not None else -1)
        c["clearance"].append(record.clearance.surface)
        c["sphere_clearance"].append(record.clearance.sphere)
        c["nearest"].append(record.clearance.nearest)
        c["goal_distance"].append(record.goal_distance)

    def trajectory(self) -> dict[str, NDArray[Any]]:
        c = self.columns
        floats = {"speed", "clearance", "sphere_clearance", "goal_distance"}
        ints = {"cone", "nearest"}
        return {
            k: np.asarray(v, dtype=float if k in floats else int if k in ints else None)
            for k, v in c.items()
        }


class Simulation:
    """A closed-loop run that can be stepped: perceive, plan, integrate, check.

    :func:`simulate` runs one to the end; step it yourself to drive it from another loop (a
    learning agent, a ROS node), optionally with your own commands::

        sim = Simulation(load_scenario("fig08_single"), "vcone")
        while not sim.done:
            observation = sim.observe()        # the scan (or spheres) the planner would see
            record = sim.step()                # or sim.step(my_command)
        result = sim.result()

    Each :meth:`step` at time ``t`` with state ``x(t)``: (1) the FCL safety check
    (:class:`~vcnav_perception.world.collision.ClearanceMonitor`; ``<= 0`` is a collision), (2) the
    :class:`TerminationRule`, (3) perception and covering spheres as the planner needs them
    (:meth:`observe`), (4) the planner's command (or yours), constrained and integrated over
    ``dt`` (eq. 1-7).

    Parameters
    ----------
    scenario : Scenario
    planner : str or Planner, optional
        A name in :data:`~vcnav_perception.registry.planners` or a planner object; default the
        scenario's ``planner.name``.
    perception : str or Perception, optional
        A name in :data:`~vcnav_perception.registry.perceptions` or a backend object; default
        the scenario's. Unused (not built) for planners that do not use a scan.
    integrator : {'geodesic', 'euler'}, optional
        Default the scenario's ``planner.integrator``.
    render : {'auto', 'full', 'scan'}, optional
        What a camera backend renders (:data:`~vcnav_perception.camera.pinhole.RENDER_MODES`);
        default the scenario's ``camera.render`` for a backend built here (a backend object
        passed in is left as it is unless this is given). ``full``: every pixel. ``scan``:
        scan-only frames, the pixels the cone scan can read and ``NaN`` elsewhere
        (:class:`~vcnav_perception.camera.frames.ScanWindow`); the scans, hence every decision,
        are the same. ``auto`` (the default): scan-only unless something reads the images:
        an ``on_step`` observer given to :meth:`run` (recorders, videos, Rerun: they get
        full frames), ``prediction: tracked`` (the tracker segments the whole image), or a
        sensor model, noise or preprocessing (they read the whole image). Every
        :attr:`StepRecord.frame` says which it holds (``frame.window``); ``summary.json``
        reports it as ``render``.

    Raises
    ------
    InputError
        ``render='scan'`` with ``prediction: tracked`` (field ``camera.render``).
    """

    def __init__(
        self,
        scenario: Scenario,
        planner: str | Planner | None = None,
        perception: str | Perception | None = None,
        *,
        integrator: str | None = None,
        render: str | None = None,
    ):
        self.scenario = scenario
        self.planner: Planner = (
            build_planner(scenario, planner)
            if planner is None or isinstance(planner, str)
            else planner
        )
        self.perception: Perception | None = None
        #: ``render`` was ``auto`` and resolved to ``scan``: :meth:`run` with an observer
        #: switches to full frames.
        self._auto_scan = False
        if self.planner.uses_scan:
            if perception is None or isinstance(perception, str):
                mode = render if render is not None else scenario.camera.render
                self.perception = build_perception(scenario, perception, render=mode)
                self._auto_scan = mode == "auto" and self.render == "scan"
            else:
                self.perception = perception
                if render is not None:
                    self._auto_scan = set_render(perception, render, file=scenario.source)
        elif render is not None:
            set_render(None, render)  # no backend: the mode is checked only
        self.integrator = integrator or scenario.planner.integrator
        self.planner.reset()
        uav = scenario.uav
        for obstacle in scenario.obstacles:
            obstacle.prepare()  # BVHs built now, not at the first close approach
        self.monitor = ClearanceMonitor(scenario.obstacles, uav.radius)
        self.state = VehicleState.create(uav.start, uav.heading, uav.v_max)
        self.index = 0
        self.end_reason: str | None = None
        self.termination = TerminationRule(scenario)
        self.metrics = RunMetrics(scenario, self.planner.name)
        #: Scores a tracked prediction against the truth (``summary['tracking']``).
        self.track_evaluator: TrackEvaluator | None = None
        if isinstance(self.perception, PredictivePerception) and isinstance(
            self.perception.source, TrackedSource
        ):
            confirm = self.perception.source.config.tracker.confirm_hits
            self.track_evaluator = TrackEvaluator(entry_frames=confirm - 1)
        self._observed: tuple[int, Observation, dict[str, float]] | None = None

    @property
    def time(self) -> float:
        """Simulated time of the current state, s."""
        return self.index * self.scenario.dt

    @property
    def render(self) -> str | None:
        """What the camera backend renders, ``full`` or ``scan`` (``None``: a backend without
        images, or one that renders full frames only)."""
        return getattr(self.perception, "render", None)

    @property
    def done(self) -> bool:
        """True once a step has ended the run (:attr:`end_reason` says why)."""
        return self.end_reason is not None

    @property
    def max_steps(self) -> int:
        """Steps until the time limit."""
        return self.termination.max_steps

    def observe(self) -> Observation:
        """What the planner sees at the current state (cached until the next :meth:`step`)."""
        return self._observe()[0]

    def _observe(self) -> tuple[Observation, dict[str, float]]:
        """The observation and the seconds its phases took (``render``, ``scan``)."""
        if self._observed is None or self._observed[0] != self.index:
            t = self.time
            t0 = time.perf_counter()
            phases: dict[str, float] = {}
            scan = None
            if self.perception is not None:
                scan = self.perception.scan(self.state, t)
                phases.update(
                    {p: v for p, v in self.perception.timings.items() if p in _PERCEPTION_PHASES}
                )
                if self.track_evaluator is not None:
                    self._score_tracks(t)
            spheres = None
            if self.planner.uses_spheres:
                obstacles = self.scenario.obstacles
                spheres = ObstacleSpheres(
                    obstacles.sphere_centers(t), obstacles.radii, obstacles.velocities(t)
                )
            if self.perception is None:
                phases["scan"] = time.perf_counter() - t0
            prediction = getattr(self.perception, "prediction", None)
            goal = self.scenario.uav.goal
            observation = Observation(t, self.state, goal, scan, spheres, prediction)
            self._observed = (self.index, observation, phases)
        return self._observed[1], self._observed[2]

    def _score_tracks(self, t: float) -> None:
        """The tracks behind the scan at ``t`` against the simulator's truth (the evaluator
        reads it; the perception and the planner never do)."""
        sense = self.perception
        if not isinstance(sense, PredictivePerception) or self.track_evaluator is None:
            return
        tracks, frame = sense.tracks, sense.frame
        if tracks is None or frame is None or frame.T_world_cam is None:
            return
        obstacles = self.scenario.obstacles
        centers, radii = obstacles.sphere_centers(t), obstacles.radii
        reach = (
            sense.source.config.tracker.max_range
            if isinstance(sense.source, TrackedSource)
            else np.inf
        )
        if frame.depth is None:  # an unusable frame measured nothing
            visible = np.zeros(len(centers), dtype=bool)
        else:
            visible = spheres_measured(
                frame.depth, frame.camera, frame.T_world_cam, centers, radii, reach
            )
        moving = np.array([not isinstance(o.motion, Static) for o in obstacles], dtype=bool)
        self.track_evaluator.update(
            tracks, centers, obstacles.velocities(t), radii, visible, moving=moving
        )

    def step(self, command: Command | None = None) -> StepRecord:
        """Advance one step (see the class docstring); returns its record.

        Parameters
        ----------
        command : Command, optional
            Apply this instead of the planner's command (the planner is not called).

        Raises
        ------
        RuntimeError
            When the run has already ended.
        """
        if self.done:
            raise RuntimeError(f"the run has ended ({self.end_reason}); see result()")
        t, state = self.time, self.state
        t_step = time.perf_counter()
        clearance = self.monitor.check(state.position, t)
        phases = {"clearance": time.perf_counter() - t_step}
        self.metrics.contact(t, clearance)
        goal_distance = float(np.linalg.norm(self.scenario.uav.goal - state.position))
        reason = self.termination.check(self.index, goal_distance, bool(clearance.colliding))
        if reason is not None:
            self.end_reason = reason
            if reason == "reached":
                self.metrics.reached_at = t
            record = StepRecord(
                self.index, t, state, clearance, goal_distance, None, state.speed, np.zeros(3)
            )
            self.metrics.add(record, phases, None)
            return record
        observation, perceive_phases = self._observe()
        phases.update(perceive_phases)
        if command is None:
            t1 = time.perf_counter()
            command = self.planner.command(observation)
            timings = getattr(self.planner, "timings", {})
            phases["select"] = timings.get("select", 0.0)
            phases["control"] = timings.get("control", time.perf_counter() - t1)
        limits = self.scenario.uav.limits
        next_state, speed, w = step(state, command, limits, self.scenario.dt, self.integrator)  # type: ignore[arg-type]
        frame = None if self.perception is None else self.perception.frame
        record = StepRecord(
            self.index, t, state, clearance, goal_distance, command, speed, w,
            observation.scan, frame, observation.prediction,
        )  # fmt: skip
        self.metrics.add(record, phases, time.perf_counter() - t_step)
        self.state = next_state
        self.index += 1
        return record

    def run(
        self,
        *,
        progress: ProgressMode = False,
        on_step: Callable[[StepRecord], None] | None = None,
    ) -> SimulationResult:
        """Step until the run ends; returns :meth:`result`.

        Parameters
        ----------
        progress : bool or {'bar', 'lines'}
            Progress over simulated steps on stderr
            (:class:`~vcnav_perception._shared.progress.Progress`): ``True``/``'bar'`` a bar,
            ``'lines'`` a line every few seconds, ``False`` none.
        on_step : callable, optional
            Called with every :class:`StepRecord` (recording, streaming output).
        """
        if on_step is not None:
            self._frames_for_observer()
        label = f"{self.scenario.name} [{self.planner.name}]"
        with Progress(self.max_steps, label, mode=progress, unit="step") as bar:
            while not self.done:
                record = self.step()
                if on_step is not None:
                    on_step(record)
                bar.update(1)
        return self.result()

    def _frames_for_observer(self) -> None:
        """An observer reads the frames: ``auto`` renders full ones from now on (a cached
        scan-only observation is taken again; the scan is the same)."""
        perception: Any = self.perception
        if self._auto_scan:
            perception.render = "full"
            self._auto_scan = False
            if self._observed is not None and self._observed[0] == self.index:
                self._observed = None
        elif self.render == "scan":
            log.warning(
                "%s: camera.render is scan: the frames on_step receives hold only the pixels "
                "the cone scan reads (NaN elsewhere, frame.window)",
                self.scenario.name,
            )

    def result(self) -> SimulationResult:
        """The finished run's summary and trajectory.

        Raises
        ------
        RuntimeError
            When the run has not ended yet (step until :attr:`done`).
        """
        if self.end_reason is None:
            raise RuntimeError("the run has not ended; call step() until done")
        metrics = self.metrics
        trajectory = metrics.trajectory()
        summary = _summary(
            self.scenario,
            self.planner,
            self.perception,
            self.integrator,
            trajectory,
            self.end_reason,
            metrics,
        )
        ev = self.track_evaluator
        summary["tracking"] = None if ev is None else ev.metrics().as_dict()
        sense = self.perception
        health = None
        if isinstance(sense, PredictivePerception) and isinstance(sense.source, TrackedSource):
            health = sense.source.tracker.health.as_dict()
            if health["degraded"]:
                log.warning(
                    "%s: tracking degraded (prediction: tracked): %s; moving track on %.0f %% "
                    "of the frames; see %s",
                    self.scenario.name,
                    health["reason"],
                    100 * health["moving_track_share"],
                    health["hint"],
                )
        summary["tracker_health"] = health
        return SimulationResult(summary, trajectory, self.scenario, list(metrics.events))


def simulate(
    scenario: Scenario,
    planner: str | Planner | None = None,
    perception: str | Perception | None = None,
    *,
    integrator: str | None = None,
    progress: ProgressMode = False,
    on_step: Callable[[StepRecord], None] | None = None,
    render: str | None = None,
) -> SimulationResult:
    """Fly a scenario in closed loop, to the end (see :class:`Simulation`).

    Parameters
    ----------
    scenario : Scenario
    planner : str or Planner, optional
        A registered name (``vcone``, ``vcone-modified``, ``wsg``, ``yab``, plug-ins) or a
        planner object; default the scenario's ``planner.name``.
    perception : str or Perception, optional
        A registered name (``spheres``, ``rays``, ``depth``, plug-ins) or a backend object;
        default the scenario's. Planners that do not use a scan ignore it.
    integrator : {'geodesic', 'euler'}, optional
        Default the scenario's ``planner.integrator``.
    progress : bool or {'bar', 'lines'}
        Progress over simulated steps on stderr (see :meth:`Simulation.run`).
    on_step : callable, optional
        Called with a :class:`StepRecord` after every step (recording, streaming output).
    render : {'auto', 'full', 'scan'}, optional
        What a camera backend renders (see :class:`Simulation`); default the scenario's
        ``camera.render`` (``auto``: scan-only frames unless ``on_step`` is given).

    Returns
    -------
    SimulationResult
    """
    sim = Simulation(scenario, planner, perception, integrator=integrator, render=render)
    return sim.run(progress=progress, on_step=on_step)


def _finite_min(values: NDArray[np.float64]) -> float | None:
    finite = values[np.isfinite(values)]
    return round(float(finite.min()), 6) if finite.size else None


def _summary(
    scenario: Scenario,
    plan: Planner,
    sense: Perception | None,
    integrator: str,
    tr: dict[str, NDArray[Any]],
    outcome: str,
    metrics: RunMetrics,
) -> dict[str, Any]:
    """The ``summary.json`` dict of a finished run.

    Every figure is continuous in the flight or counts discrete events the flight decides,
    never a quantity thresholded at zero, so none flips with the last bit of floating point:

    * ``control_effort`` (rad): ``sum |w| dt`` over the turn rate *applied* (the heading's
      rotation per step, :func:`~vcnav_perception.world.kinematics.step`), not the commanded one,
      which sliding-mode steering saturates to ``W_max`` at any heading error;
    * ``path_length_m``: the sum of the steps' lengths; ``min_clearance_m`` and
      ``min_sphere_clearance_m``: the smallest FCL distances over the steps;
    * ``mode_switches``: steps whose mode differs from the step before (the planner's
      decisions, on scans thresholded at the clearance ``rho``, not at zero);
      ``avoidance_steps``, ``fallback_steps``: steps in those modes;
    * ``collisions``: contact events (one per obstacle per contact), ``time_to_goal_s``:
      the first step within the goal tolerance.
    """
    dt = scenario.dt
    modes = tr["mode"][:-1]
    speeds = tr["speed"][:-1]
    turn = np.linalg.norm(tr["turn_rate"][:-1], axis=1) if len(modes) else np.zeros(0)
    path = (
        np.linalg.norm(np.diff(tr["position"], axis=0), axis=1).sum() if len(tr["t"]) > 1 else 0.0
    )
    reached_at = metrics.reached_at
    reached = reached_at is not None
    collided = metrics.collisions > 0
    final_outcome = "collided" if collided else outcome
    return {
        "scenario": scenario.name,
        "planner": plan.name,
        "perception": COVERING_SPHERES if sense is None else sense.name,
        "prediction": sense.source.name if isinstance(sense, PredictivePerception) else "none",
        "render": getattr(sense, "render", None),
        "clearance_m": None if sense is None else float(sense.clearance),
        "integrator": integrator,
        "seed": scenario.seed,
        "outcome": final_outcome,
        "end_reason": outcome,
        "reached": reached,
        "collided": collided,
        "collisions": metrics.collisions,
        "collision_steps": metrics.collision_steps,
        "time_to_goal_s": None if reached_at is None else round(reached_at, 6),
        "path_length_m": round(float(path), 6),
        "min_clearance_m": _finite_min(tr["clearance"]),
        "min_sphere_clearance_m": _finite_min(tr["sphere_clearance"]),
        "final_goal_distance_m": round(float(tr["goal_distance"][-1]), 6),
        "steps": len(modes),
        "simulated_time_s": round(float(tr["t"][-1]), 6),
        "control_effort": round(float(np.sum(turn) * dt), 6),
        "mode_switches": int(np.count_nonzero(modes[1:] != modes[:-1])) if len(modes) > 1 else 0,
        "avoidance_steps": int(np.count_nonzero(modes == "avoidance")),
        "fallback_steps": metrics.fallback_steps,
        "mean_speed_mps": round(float(np.mean(speeds)), 6) if len(speeds) else None,
        "cones": {
            "height_m": scenario.cones.height,
            "half_angles_deg": list(scenario.cones.half_angles_deg),
            "boundaries": scenario.cones.boundaries,
        },
        "uav_radius_m": scenario.uav.radius,
        "timing_ms": {
            "step": timing_ms(metrics.step_seconds),
            **{phase: timing_ms(v) for phase, v in metrics.phases.items() if v},
        },
    }
