"""Planners and perception backends by name: one registry per kind, open to plug-ins.

Every place that takes a planner or perception *name* — scenario files, pipelines, the command
line, :func:`~vcnav_perception.simulation.simulate` — looks it up here, so a plug-in is usable
by name everywhere once it is registered.

An entry is a :class:`Plugin`: a name, a **factory** ``factory(scenario, **params) -> object``
that builds the planner (:class:`~vcnav_perception.planners.base.Planner`) or perception
backend (:class:`~vcnav_perception.perception.base.Perception`) for a scenario, and the
:class:`Param` list of its own parameters. Those parameters come from the scenario file's
section named after the plug-in (``planner: {wsg: {margin: 0.25}}``,
``perception: {my-lidar: {beams: 64}}``) or from a pipeline job, and are validated when the
file is loaded, with errors naming the field.

Third-party packages register through entry points; each loads a :class:`Plugin` or a bare
factory (whose optional ``params`` attribute lists its :class:`Param` and whose docstring's
first line describes it)::

    [project.entry-points."vcnav_perception.planners"]
    straight = "vcnav_straight:plugin"

    [project.entry-points."vcnav_perception.perception"]
    oracle = "vcnav_straight:oracle_perception"

Entry points are read once, the first time a registry is asked for a name it does not hold;
:meth:`Registry.refresh` reads them again. A plug-in cannot replace a built-in name.

An entry *declares* what the rest of the package needs to know about it without building it,
so that no module matches on names: a planner whether it decides from a cone scan
(:attr:`Plugin.uses_scan`) and, for a vision-cone planner, its switching rule
(:attr:`Plugin.switching`); a perception backend whether its scans come with depth frames
(:attr:`Plugin.frames`, which ``prediction: tracked`` and the camera flags need).

This module also *builds*: :func:`build_planner` and :func:`build_perception` (with the
prediction wrapper, :func:`predictive_perception`), the prediction check
(:func:`check_prediction`) and the render mode (:func:`set_render`) live here and nowhere
else. The scenario they take is a :class:`~vcnav_perception.scenario.Scenario`; it is not
imported (``scenario`` checks its names against these registries when a file is loaded, so it
stands above this module), hence the ``Any`` in the signatures.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from importlib import metadata
from typing import Any

import numpy as np

from ._shared.config import Fields, Param
from ._shared.errors import InputError, one_of
from .camera.pinhole import RENDER_MODES
from .perception.base import CameraPerception, Perception
from .perception.depth import DepthPerception
from .perception.predictive import GoalPath, OracleSource, PredictivePerception, TrackedSource
from .perception.rays import RayPerception
from .perception.spheres import SpherePerception
from .planners.base import Planner
from .planners.vcone import VConePlanner
from .planners.wsg import WSGPlanner
from .planners.yab import YABPlanner
from .prediction.moving_spheres import PREDICTIONS
from .world.obstacles import ObstacleSet, Static

__all__ = [
    "COVERING_SPHERES",
    "PAPER_PLANNERS",
    "Param",
    "Plugin",
    "Registry",
    "build_perception",
    "build_planner",
    "check_prediction",
    "perceptions",
    "planner_uses_scan",
    "planners",
    "predictive_perception",
    "set_render",
    "vision_cone_planners",
]

#: A :class:`~vcnav_perception.scenario.Scenario` (not imported: see the module docstring).
Scenario = Any

log = logging.getLogger("vcnav")


@dataclass(frozen=True)
class Plugin:
    """A registered planner or perception backend (see the module docstring)."""

    name: str
    factory: Callable[..., Any]
    params: tuple[Param, ...] = ()
    description: str = ""
    #: Perception backends: whether its scans come with depth frames (``prediction:
    #: tracked`` and the depth-camera flags need them); ``None``: not declared, found out at
    #: the first scan.
    frames: bool | None = None
    #: Planners: whether it decides from a cone scan (and so needs a perception backend);
    #: ``None``: not declared, found out by building it (:func:`planner_uses_scan`).
    uses_scan: bool | None = None
    #: Planners: the vision-cone switching rule it flies (``original`` or ``modified``,
    #: :class:`~vcnav_perception.planners.vcone.VConePlanner`); ``None``: not a vision-cone
    #: planner (the accuracy benchmark and the agreement tables fly only those that declare one).
    switching: str | None = None

    def validate(
        self, params: Mapping[str, Any] | None, *, file: Any = None, path: str = ""
    ) -> dict:
        """``params`` checked against :attr:`params`: a dict of the given (and defaulted)
        values; unknown keys and bad values raise :class:`InputError` naming ``path.key``."""
        f = Fields(dict(params or {}), file, path)
        out = {p.name: p.read(f) for p in self.params}
        f.finish()
        return {k: v for k, v in out.items() if v is not None}

    def create(
        self,
        scenario: Scenario,
        params: Mapping[str, Any] | None = None,
        *,
        file: Any = None,
        path: str = "",
    ) -> Any:
        """The object for ``scenario``, built with validated ``params``.

        An :class:`InputError` of the factory that names no file gets ``file`` and a field
        under ``path`` (``planner.wsg.margin``).
        """
        values = self.validate(params, file=file, path=path)
        try:
            return self.factory(scenario, **values)
        except InputError as exc:
            if exc.file is not None:
                raise
            field = ".".join(p for p in (path, exc.field) if p) or None
            raise InputError(exc.reason, file=file, field=field) from exc


def _as_plugin(name: str, target: Any) -> Plugin:
    """An entry point's target as a :class:`Plugin` registered under the entry point's name."""
    if isinstance(target, Plugin):
        return replace(target, name=name)
    if not callable(target):
        raise TypeError(f"entry point {name!r} is neither a Plugin nor a factory")
    doc = (getattr(target, "__doc__", None) or "").strip().splitlines()
    params = tuple(getattr(target, "params", ()))
    declared = {k: getattr(target, k, None) for k in ("frames", "uses_scan", "switching")}
    return Plugin(name, target, params, doc[0] if doc else "", **declared)


class Registry(Mapping[str, Plugin]):
    """Name -> :class:`Plugin` for one kind (``planner`` or ``perception``).

    Parameters
    ----------
    kind : str
        What the entries are, for messages.
    group : str
        The entry-point group third-party packages register in.
    """

    def __init__(self, kind: str, group: str):
        self.kind = kind
        self.group = group
        self._builtin: dict[str, Plugin] = {}
        self._external: dict[str, Plugin] | None = None

    # -- registration --------------------------------------------------------------------
    def register(
        self,
        name: str,
        factory: Callable[..., Any],
        *,
        params: tuple[Param, ...] = (),
        description: str = "",
        frames: bool | None = None,
        uses_scan: bool | None = None,
        switching: str | None = None,
    ) -> Plugin:
        """Add an entry (in-process: built-ins, or a user's own in a script or notebook);
        ``frames``, ``uses_scan`` and ``switching`` are its declarations (:class:`Plugin`)."""
        if not name or not isinstance(name, str):
            raise ValueError(f"{self.kind} name must be a non-empty string, got {name!r}")
        if name in self._builtin:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        plugin = Plugin(name, factory, tuple(params), description, frames, uses_scan, switching)
        self._builtin[name] = plugin
        return plugin

    def unregister(self, name: str) -> None:
        """Remove an in-process entry (tests, notebooks)."""
        self._builtin.pop(name, None)

    def refresh(self) -> None:
        """Read the entry points again (after installing a plug-in in a running process)."""
        self._external = None

    def _plugins(self) -> dict[str, Plugin]:
        if self._external is None:
            self._external = {}
            for ep in metadata.entry_points(group=self.group):
                if ep.name in self._builtin:
                    log.warning(
                        "ignoring %s plug-in %r from %s: the name is built in",
                        self.kind,
                        ep.name,
                        ep.value,
                    )
                    continue
                try:
                    self._external[ep.name] = _as_plugin(ep.name, ep.load())
                except Exception as exc:  # a broken plug-in must not break the package
                    log.warning(
                        "cannot load %s plug-in %r (%s): %s", self.kind, ep.name, ep.value, exc
                    )
        return {**self._external, **self._builtin}

    # -- lookup --------------------------------------------------------------------------
    def __getitem__(self, name: str) -> Plugin:
        if name in self._builtin:
            return self._builtin[name]
        return self._plugins()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._plugins())

    def __len__(self) -> int:
        return len(self._plugins())

    def names(self) -> tuple[str, ...]:
        """Every name, built-ins first, in registration order."""
        return (*self._builtin, *(n for n in self._plugins() if n not in self._builtin))

    def lookup(self, name: Any, *, file: Any = None, field: str | None = None) -> Plugin:
        """The entry for ``name``, or :class:`InputError` listing the known names."""
        if isinstance(name, str) and name in self:
            return self[name]
        raise InputError(
            f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}",
            file=file,
            field=field,
        )


#: The paper's method (both switching rules) and its two comparison methods.
PAPER_PLANNERS: tuple[str, ...] = ("vcone", "vcone-modified", "wsg", "yab")

#: Planners by name: ``vcone``, ``vcone-modified``, ``wsg``, ``yab`` and plug-ins.
planners = Registry("planner", "vcnav_perception.planners")
#: Perception backends by name: ``spheres``, ``rays``, ``depth`` and plug-ins.
perceptions = Registry("perception", "vcnav_perception.perception")


#: What a planner that reads no cone scan perceives: the obstacles' covering spheres, named
#: as the backend that measures them (``summary.json``'s ``perception`` of a ``wsg`` or ``yab``
#: flight, a Monte Carlo line's label).
COVERING_SPHERES = "spheres"


def vision_cone_planners() -> tuple[str, ...]:
    """The planners that declare a vision-cone switching rule (:attr:`Plugin.switching`):
    ``vcone``, ``vcone-modified`` and plug-ins that declare one."""
    return tuple(n for n in planners.names() if planners[n].switching is not None)


def check_vision_cone_planner(name: Any, *, field: str | None = None, file: Any = None) -> str:
    """``name`` if it is a vision-cone planner (:func:`vision_cone_planners`), else
    :class:`InputError` naming ``field``."""
    known = vision_cone_planners()
    if name not in known:
        raise InputError(
            f"must be {' or '.join(known)} (the planners that see through the camera), "
            f"got {name!r}",
            file=file,
            field=field,
        )
    return str(name)


# ----------------------------------------------------------------------------- building
def planner_uses_scan(scenario: Scenario, name: str) -> bool:
    """Whether planner ``name`` decides from a cone scan: its declaration
    (:attr:`Plugin.uses_scan`), else the built planner's ``uses_scan``."""
    plugin = planners.lookup(name, file=scenario.source, field="planner.name")
    if plugin.uses_scan is not None:
        return plugin.uses_scan
    return build_planner(scenario, name).uses_scan


def build_planner(scenario: Scenario, name: str | None = None) -> Planner:
    """The planner ``name`` (default: the scenario's ``planner.name``), built by its
    :data:`planners` entry with the scenario's parameters for it."""
    name = name or scenario.planner.name
    plugin = planners.lookup(name, file=scenario.source, field="planner.name")
    return plugin.create(
        scenario, scenario.planner.params_for(name), file=scenario.source, path=f"planner.{name}"
    )


def check_prediction(
    prediction: str, mode: str, *, file: Any = None, field: str = "perception.prediction"
) -> None:
    """Refuse ``prediction: tracked`` on a backend registered without depth frames
    (``spheres``, ``rays``): there is no depth stream to track. A backend that declares
    nothing is found out at its first scan."""
    if prediction == "tracked" and mode in perceptions and perceptions[mode].frames is False:
        raise InputError(
            f"tracked needs a camera backend (one whose scans come with depth frames, such "
            f"as depth); {mode!r} has none (use oracle for the true motion)",
            file=file,
            field=field,
        )


def build_perception(
    scenario: Scenario, name: str | None = None, *, render: str | None = None
) -> Perception:
    """The perception backend ``name`` (default: the scenario's ``perception.mode``), built by
    its :data:`perceptions` entry with the scenario's parameters for it; with
    ``perception.prediction: oracle | tracked`` wrapped in a
    :class:`~vcnav_perception.perception.predictive.PredictivePerception`.

    ``render`` (:data:`~vcnav_perception.camera.pinhole.RENDER_MODES`) is applied by
    :func:`set_render`; default the scenario's ``camera.render``, with ``auto`` read as
    ``full`` (nothing here knows whether the frames are read; a
    :class:`~vcnav_perception.simulation.Simulation` passes ``auto`` on).
    """
    name = name or scenario.perception.mode
    plugin = perceptions.lookup(name, file=scenario.source, field="perception.mode")

    def make(sc: Scenario) -> Perception:
        params = sc.perception.params_for(name)
        return plugin.create(sc, params, file=sc.source, path=f"perception.{name}")

    prediction = scenario.perception.prediction_for(name)
    if prediction == "none":
        built = make(scenario)
    else:
        check_prediction(prediction, name, file=scenario.source)
        built = predictive_perception(scenario, prediction, make)
    if render is None:
        render = "scan" if scenario.camera.render == "scan" else "full"
    set_render(built, render, file=scenario.source)
    return built


def predictive_perception(
    scenario: Scenario, source: str, make_base: Callable[[Scenario], Perception]
) -> PredictivePerception:
    """A :class:`PredictivePerception` for ``scenario`` around the backend ``make_base``
    builds (a registry entry's factory with the scenario's parameters for it); the caller
    has checked ``source`` against the backend (:func:`check_prediction`).

    Parameters
    ----------
    scenario : Scenario
    source : {'oracle', 'tracked'}
    make_base : callable
        ``make_base(scenario) -> Perception``.

    Raises
    ------
    InputError
        An unknown ``source`` (field ``perception.prediction``).
    """
    if source not in PREDICTIONS or source == "none":
        raise InputError(
            f"must be oracle or tracked here, got {source!r}", field="perception.prediction"
        )
    uav = scenario.uav
    speed = uav.v_avoid
    if source == "tracked":
        cfg = scenario.perception.tracking
        if cfg.tracker.max_speed is None:
            cfg = replace(cfg, tracker=replace(cfg.tracker, max_speed=scenario.v_obs))
        base = make_base(scenario)
        # the memory holds what can reach the way as far as the cones look (GoalPath)
        path = GoalPath(
            uav.goal,
            (uav.v_max, speed),
            scenario.cones.max_length / min(speed, uav.v_max),
            base.clearance,
        )
        return PredictivePerception(base, TrackedSource(cfg, path), speed)
    horizon = scenario.cones.max_length / min(speed, uav.v_max)
    oracle = OracleSource(scenario.obstacles, horizon)
    base = make_base(scenario)
    if isinstance(base, CameraPerception):
        return PredictivePerception(base, oracle, speed)
    static = ObstacleSet([o for o in scenario.obstacles if isinstance(o.motion, Static)])
    base = make_base(replace(scenario, obstacles=static))
    return PredictivePerception(base, oracle, speed, base_without_predicted=True)


def set_render(perception: Perception | None, mode: str, *, file: Any = None) -> bool:
    """Apply ``mode`` (``auto | full | scan``) to a camera backend that can render scan-only
    frames (an attribute ``render``, a property ``scan_only_possible``); backends without one
    render what they render (``None``: no backend, ``mode`` is checked only). ``auto`` renders
    scan-only frames when the backend can.

    Returns
    -------
    bool
        Whether ``auto`` chose ``scan`` (a reader of the frames switches back to ``full``).

    Raises
    ------
    InputError
        ``mode`` not in :data:`~vcnav_perception.camera.pinhole.RENDER_MODES` (field
        ``render``), or refused by the backend (field ``camera.render``: ``scan`` with a
        sensor model, noise, ``unknown: near`` or ``prediction: tracked``).
    """
    if mode not in RENDER_MODES:
        raise InputError(one_of(RENDER_MODES, mode), field="render")
    target: Any = perception
    if not hasattr(target, "render"):
        return False
    if mode == "auto":
        mode = "scan" if getattr(target, "scan_only_possible", False) else "full"
        target.render = mode
        return mode == "scan"
    try:
        target.render = mode
    except InputError as exc:
        raise InputError(exc.reason, file=file, field="camera.render") from exc
    return False


# ----------------------------------------------------------------------------- built-ins
def _vcone_factory(switching: str) -> Callable[..., Any]:
    def factory(scenario: Scenario) -> Any:
        uav = scenario.uav
        return VConePlanner(
            scenario.cones,
            uav.limits,
            uav.v_avoid,
            switching=switching,
            all_free=scenario.planner.all_free,
        )

    return factory


def _wsg(scenario: Scenario, **params: Any) -> Any:
    uav = scenario.uav
    return WSGPlanner(uav.limits, uav.v_avoid, uav.radius, **params)


def _yab(scenario: Scenario, **params: Any) -> Any:
    uav = scenario.uav
    return YABPlanner(uav.limits, uav.v_avoid, uav.radius, **params)


planners.register(
    "vcone",
    _vcone_factory("original"),
    description="vision cones, original switching (goal only when no cone sees an obstacle)",
    uses_scan=True,
    switching="original",
)
planners.register(
    "vcone-modified",
    _vcone_factory("modified"),
    description="vision cones, modified switching (goal as soon as the innermost cone is clear)",
    uses_scan=True,
    switching="modified",
)
planners.register(
    "wsg",
    _wsg,
    params=WSGPlanner.PARAMS,
    description="Wang-Savkin-Garratt 2018: the nearest obstacle's enlarged 2D vision cone",
    uses_scan=False,
)
planners.register(
    "yab",
    _yab,
    params=YABPlanner.PARAMS,
    description="Yang-Alvarez-Bruggemann 2013: constant bearing to the nearest obstacle",
    uses_scan=False,
)


def _spheres(scenario: Scenario) -> Any:
    return SpherePerception(
        scenario.obstacles, scenario.cones, scenario.clearance, scenario.perception.unknown
    )


def _rays(scenario: Scenario) -> Any:
    pc = scenario.perception
    return RayPerception(
        scenario.obstacles,
        scenario.cones,
        scenario.clearance,
        pc.unknown,
        method=pc.ray_method,
        rings=pc.rings,
        ring_rays=pc.ring_rays,
    )


def _depth(scenario: Scenario) -> Any:
    cam = scenario.camera
    return DepthPerception(
        scenario.obstacles,
        scenario.cones,
        scenario.clearance,
        cam.camera,
        scenario.perception.unknown,
        mount=cam.mount,
        min_range=cam.min_range,
        max_range=cam.max_range,
        sampling=cam.sampling,
        noise_std=cam.noise_std,
        sensor=cam.sensor,
        preprocess=cam.preprocess,
        rng=np.random.default_rng(scenario.seed),
    )  # renders full frames; build_perception applies camera.render (set_render)


perceptions.register(
    COVERING_SPHERES,
    _spheres,
    description="exact distances to covering spheres (the paper's assumption)",
    frames=False,
)
perceptions.register(
    "rays", _rays, description="rays (or FCL capsules) against the obstacle meshes", frames=False
)
perceptions.register(
    "depth",
    _depth,
    description="a simulated depth camera; the cones read off the image",
    frames=True,
)
