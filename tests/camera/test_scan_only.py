"""Scan-only rendering (``camera.render``; vcnav_perception/camera/rendering.py "Scan-only frames",
DepthPerception's ``render``, the Simulation's choice): the window holds every pixel that can
block, the scan and every decision are the same as on full frames, and a frame says what it
holds."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from helpers import unit, write_yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import vcnav_perception.camera.rendering as rendering
from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.resources import builtin_names, resolve
from vcnav_perception.batch.executor import Threads, limited_threads
from vcnav_perception.camera.frames import DepthFrame
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.rendering import DepthRenderer
from vcnav_perception.perception.depth import DepthPerception
from vcnav_perception.prediction.tracking import Tracker, TrackerConfig
from vcnav_perception.scenario import load_scenario, scenario_from_dict
from vcnav_perception.simulation import Simulation, simulate
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.vision.scan import ConeScan
from vcnav_perception.world.geometry import rotation_from_euler_deg
from vcnav_perception.world.kinematics import VehicleState
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Static,
    body_mesh,
    load_mesh,
    make_primitive,
)

VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
CONES = VisionCones()  # 5, 10, 15, 20 deg, h = 3.5 m, M = 100
RHO = 0.25

pytestmark = pytest.mark.usefixtures("quiet_logs")


def _shape(kind: str, scale: float) -> object:
    mesh = load_mesh(resolve("mesh", kind)) if "." in kind else make_primitive(kind)
    return body_mesh(mesh, scale)


def _scene(rng: np.random.Generator, position: NDArray[np.float64], heading) -> ObstacleSet:
    """1-6 obstacles (spheres, boxes, capsules, rocks) around the cones of a UAV at
    ``position`` flying along ``heading``: ahead, beside the cones, abeam (reaching behind the
    camera), some moving; now and then one touching the UAV."""
    frame = cone_frame(heading)
    kinds = (("sphere", 0.5), ("box", 0.8), ("capsule", 0.35), ("rock.obj", 0.7))
    items = []
    for j in range(int(rng.integers(1, 7))):
        kind, size = kinds[int(rng.integers(len(kinds)))]
        ahead = rng.uniform(-0.5, 5.0)
        side = rng.uniform(-2.5, 2.5, 2)
        center = position + ahead * frame.axis + side[0] * frame.right + side[1] * frame.up
        velocity = rng.normal(size=3) * 0.3
        items.append(
            Obstacle(
                f"{kind}{j}",
                _shape(kind, size * rng.uniform(0.5, 1.5)),
                ConstantVelocity(center, velocity),
                rotation_from_euler_deg(rng.uniform(0.0, 360.0, 3)),
            )
        )
    return ObstacleSet(items)


def _same_scan(a: ConeScan, b: ConeScan) -> None:
    np.testing.assert_array_equal(a.free, b.free)
    np.testing.assert_array_equal(a.known, b.known)
    np.testing.assert_array_equal(a.range, b.range)  # NaN == NaN here; every range, any length
    np.testing.assert_array_equal(a.frame.matrix, b.frame.matrix)


def _could_block(depth: NDArray[np.float32], axis, theta: float, rho: float, reach: float):
    """The pixels of a full frame whose surface point meets the necessary condition to block
    some boundary (rendering.py: ``r <= rho``, or ``r <= reach`` and ``gamma <= theta +
    asin(rho / r)``), computed from the image alone."""
    r = depth.astype(np.float64) * VGA.pixel_ray_norms
    gamma = np.arccos(np.clip(VGA.pixel_directions @ axis, -1.0, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        wide = theta + np.arcsin(np.minimum(1.0, rho / r))
        return np.isfinite(r) & ((r <= rho) | ((r <= reach) & (gamma <= wide)))


# --------------------------------------------------------------------------- the window
@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), rho=st.sampled_from([0.1, RHO, 0.6]))
def test_the_window_holds_every_pixel_that_can_block(seed: int, rho: float) -> None:
    """Against a full render of random scenes: cone pixels read the full frame's depth where
    its range is within reach and ``+inf`` beyond, the samples read it everywhere, nothing
    else is rendered (``NaN``), and every pixel whose surface could block lies in the
    window (a property of the full image, independent of how the window was found)."""
    rng = np.random.default_rng(seed)
    position = np.zeros(3)
    heading = unit(rng.normal(size=3) * [1.0, 0.4, 0.4] + [1.5, 0.0, 0.0])
    obstacles = _scene(rng, position, heading)
    renderer = DepthRenderer(obstacles, VGA)
    pose = camera_pose(position, heading, str(rng.choice(["forward", "level"])))
    t = float(rng.uniform(0.0, 2.0))
    axis = pose[:3, :3].T @ heading
    theta, reach = float(CONES.half_angles.max()), CONES.max_length + rho
    samples = rng.choice(VGA.width * VGA.height, 300, replace=False)
    full = renderer.render(pose, t, min_range=0.05, max_range=20.0)
    image, window = renderer.render_window(
        pose, t, axis, theta, rho, reach, samples, min_range=0.05, max_range=20.0
    )
    flat, whole = image.reshape(-1), full.reshape(-1)
    np.testing.assert_array_equal(flat[window.samples], whole[window.samples])
    cone = window.cone & ~np.isin(np.arange(flat.size), samples).reshape(VGA.shape)
    with np.errstate(invalid="ignore"):
        cut = np.where(full.astype(np.float64) * VGA.pixel_ray_norms > reach, np.inf, full)
    np.testing.assert_array_equal(image[cone], cut[cone])
    assert np.isnan(image[~window.rendered]).all()
    assert not np.any(_could_block(full, axis, theta, rho, reach) & ~window.cone)
    np.testing.assert_array_equal(np.sort(window.samples), np.unique(samples))


def test_clearance_zero_renders_only_the_samples() -> None:
    obstacles = ObstacleSet(
        [Obstacle("ball", _shape("sphere", 0.5), Static(np.array([2.0, 0.0, 0.0])), np.eye(3))]
    )
    perception = DepthPerception(obstacles, CONES, 0.0, VGA, render="scan")
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    scan = perception.scan(state, 0.0)
    frame = perception.frame
    assert frame is not None and frame.window is not None and frame.depth is not None
    assert not frame.window.cone.any() and np.isnan(frame.window.half_angle)
    assert np.count_nonzero(~np.isnan(frame.depth)) == frame.window.samples.size <= 5 * 400
    _same_scan(scan, DepthPerception(obstacles, CONES, 0.0, VGA).scan(state, 0.0))


def test_a_fixed_window_misses_an_obstacle_close_beside_the_cones(monkeypatch) -> None:
    """The counterexample to a fixed window: a ball of radius 0.1 m, 0.7 m away and 35 deg
    left of the heading (outside the 20 deg outer cone), comes within ``rho`` of the outer
    cone's left boundaries (its nearest point, 0.6 m away, is 15 deg off them: 0.16 m). The
    per-frame window (44.6 deg here) sees it and the scan equals the full frame's; a window
    fixed at ``theta_max + asin(rho / reach)`` (23.6 deg, what a far surface needs) reads
    those boundaries as free."""
    heading = np.array([1.0, 0.0, 0.0])
    state = VehicleState.create([0.0, 0.0, 0.0], heading, 1.0)
    left = np.radians(35.0)
    center = 0.7 * np.array([np.cos(left), np.sin(left), 0.0])  # +y is left of +x
    ball = Obstacle("beside", _shape("sphere", 0.1), Static(center), np.eye(3))
    obstacles = ObstacleSet([ball])
    full = DepthPerception(obstacles, CONES, RHO, VGA).scan(state, 0.0)
    assert full.blocked.any()
    scan_only = DepthPerception(obstacles, CONES, RHO, VGA, render="scan")
    _same_scan(scan_only.scan(state, 0.0), full)
    reach = CONES.max_length + RHO
    fixed = float(CONES.half_angles.max() + np.arcsin(RHO / reach))
    monkeypatch.setattr(rendering, "window_angle", lambda *args: fixed)
    missed = scan_only.scan(state, 0.0)
    assert np.count_nonzero(missed.free & ~full.free) > 0  # false free


# --------------------------------------------------------------------------- the scan
@settings(deadline=None, max_examples=30)
@given(
    seed=st.integers(0, 2**32 - 1),
    rho=st.sampled_from([0.0, RHO, 0.6]),
    sampling=st.sampled_from(["bilinear", "nearest"]),
    mount=st.sampled_from(["forward", "level"]),
)
def test_scan_only_frames_give_the_same_scan(
    seed: int, rho: float, sampling: str, mount: str
) -> None:
    """On random states among random obstacles the scan of a scan-only frame equals the
    full frame's: free, known and every range (also those beyond reach: a boundary's own
    pixels are rendered in full), with and without pixels left out (``ignore``, as the
    oracle prediction leaves them)."""
    rng = np.random.default_rng(seed)
    position = rng.uniform(-1.0, 1.0, 3)
    heading = unit(rng.normal(size=3) * [1.0, 0.5, 0.5] + [1.2, 0.0, 0.0])
    obstacles = _scene(rng, position, heading)
    state = VehicleState.create(position, heading, 1.0)
    t = float(rng.uniform(0.0, 2.0))
    kw = {"sampling": sampling, "mount": mount}
    full = DepthPerception(obstacles, CONES, rho, VGA, **kw)
    part = DepthPerception(obstacles, CONES, rho, VGA, render="scan", **kw)
    a, b = full.capture(state, t), part.capture(state, t)
    assert a.full and not b.full
    _same_scan(full.scan_frame(a, state), part.scan_frame(b, state))
    ignore = rng.random(VGA.shape) < 0.3
    _same_scan(full.scan_frame(a, state, ignore=ignore), part.scan_frame(b, state, ignore=ignore))


@settings(deadline=None, max_examples=8)
@given(
    seed=st.integers(0, 2**32 - 1),
    rho=st.sampled_from([0.0, RHO]),
    sampling=st.sampled_from(["bilinear", "nearest"]),
)
def test_scan_only_frames_with_dropout_give_the_same_scan(
    seed: int, rho: float, sampling: str
) -> None:
    """With pixels lost where rendered (isolated dropouts, 6 x 6 holes; a renderer that
    loses them, as no sensor model may on a scan-only frame), the scan of a scan-only frame
    still equals the full frame's: the squares the dropout reading looks at are rendered in
    full around every lost sample pixel."""
    rng = np.random.default_rng(seed)
    position = rng.uniform(-1.0, 1.0, 3)
    heading = unit(rng.normal(size=3) * [1.0, 0.5, 0.5] + [1.2, 0.0, 0.0])
    obstacles = _scene(rng, position, heading)
    state = VehicleState.create(position, heading, 1.0)
    lost = rng.random(VGA.shape) < 0.05
    for _ in range(20):
        v, u = rng.integers(0, VGA.height - 6), rng.integers(0, VGA.width - 6)
        lost[v : v + 6, u : u + 6] = True
    renderer = DepthRenderer(obstacles, VGA)
    render, render_window = renderer.render, renderer.render_window

    def lossy(*args, **kw):
        return np.where(lost, np.float32(np.nan), render(*args, **kw))

    def lossy_window(*args, **kw):
        depth, window = render_window(*args, **kw)
        return np.where(lost, np.float32(np.nan), depth), window

    full = DepthPerception(obstacles, CONES, rho, VGA, sampling=sampling)
    part = DepthPerception(obstacles, CONES, rho, VGA, render="scan", sampling=sampling)
    full.renderer, part.renderer = renderer, renderer
    renderer.render, renderer.render_window = lossy, lossy_window  # type: ignore[method-assign]
    a, b = full.capture(state, 0.0), part.capture(state, 0.0)
    assert b.window is not None and b.depth is not None
    a_scan, b_scan = full.scan_frame(a, state), part.scan_frame(b, state)
    _same_scan(a_scan, b_scan)
    # sample pixels were lost: the squares around them were rendered too
    renderer.render_window = render_window  # type: ignore[method-assign]
    clean = part.capture(state, 0.0)
    assert clean.window is not None and b.window.samples.size > clean.window.samples.size


def test_a_scan_only_frame_is_scanned_only_at_its_own_state() -> None:
    obstacles = ObstacleSet([])
    perception = DepthPerception(obstacles, CONES, RHO, VGA, render="scan")
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    frame = perception.capture(state, 0.0)
    turned = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.2, 0.0], 1.0)
    with pytest.raises(InputError, match="scan-only frame"):
        perception.scan_frame(frame, turned)
    wider = DepthPerception(obstacles, CONES, 0.5, VGA)
    with pytest.raises(InputError, match="scan-only frame"):
        wider.scan_frame(frame, state)


def test_what_cannot_render_scan_only_says_so(tmp_path) -> None:
    obstacles = ObstacleSet([])
    with pytest.raises(InputError, match="noise") as err:
        DepthPerception(obstacles, CONES, RHO, VGA, noise_std=0.01, rng=0, render="scan")
    assert err.value.field == "render"
    with pytest.raises(InputError, match="full or scan"):
        DepthPerception(obstacles, CONES, RHO, VGA, render="auto")
    data = {
        "name": "noisy",
        "uav": {"start": [0, 0, 5], "heading": [1, 0, 0], "goal": [10, 0, 5]},
        "camera": {"render": "scan", "sensor": "d435"},
        "obstacles": [],
    }
    path = write_yaml(tmp_path, data)
    with pytest.raises(InputError, match="sensor model") as err:
        load_scenario(path)
    assert err.value.field == "camera.render" and err.value.file is not None
    data["camera"] = {"render": "half"}
    with pytest.raises(InputError, match="render"):
        load_scenario(write_yaml(tmp_path, data))


def test_the_tracker_refuses_a_scan_only_frame() -> None:
    perception = DepthPerception(ObstacleSet([]), CONES, RHO, VGA, render="scan")
    frame = perception.capture(VehicleState.create([0, 0, 0], [1, 0, 0], 1.0), 0.0)
    with pytest.raises(InputError, match="whole image"):
        Tracker(TrackerConfig()).update(frame)
    Tracker(TrackerConfig()).update(DepthFrame(frame.depth, frame.camera, frame.T_world_cam, 0.0))


# --------------------------------------------------------------------------- who decides
def _corridor(**perception: object) -> object:
    data = {
        "name": "corridor",
        "duration": 6,
        "uav": {"start": [0, 0, 5], "heading": [1, 0, 0], "goal": [20, 0, 5]},
        "obstacles": [{"name": "o1", "mesh": "sphere", "position": [4, 0.3, 5]}],
        "perception": {"mode": "depth", **perception},
    }
    return scenario_from_dict(data)


@pytest.mark.slow
def test_auto_renders_scan_only_until_an_observer_reads_the_frames() -> None:
    sc = _corridor()
    sim = Simulation(sc, "vcone")
    assert sim.render == "scan"
    records = [sim.step() for _ in range(3)]
    assert all(r.frame is not None and r.frame.window is not None for r in records)
    observed = []
    sim = Simulation(sc, "vcone")
    sim.observe()  # a scan-only observation, cached
    result = sim.run(on_step=observed.append)
    assert sim.render == "full" and result.summary["render"] == "full"
    assert all(r.frame is None or r.frame.full for r in observed) and observed[0].frame.full
    alone = simulate(sc, "vcone")
    assert alone.summary["render"] == "scan"
    drop = ("timing_ms", "render")
    assert {k: v for k, v in alone.summary.items() if k not in drop} == {
        k: v for k, v in result.summary.items() if k not in drop
    }


def test_what_needs_the_whole_image_gets_full_frames(caplog) -> None:
    assert Simulation(_corridor(prediction="tracked"), "vcone").render == "full"
    assert Simulation(_corridor(prediction="oracle"), "vcone").render == "scan"
    with pytest.raises(InputError, match="tracked") as err:
        Simulation(_corridor(prediction="tracked"), "vcone", render="scan")
    assert err.value.field == "camera.render"
    assert Simulation(_corridor(), "vcone", "rays").render is None
    assert simulate(_corridor(), "vcone", "rays").summary["render"] is None
    assert Simulation(_corridor(), "vcone", render="full").render == "full"
    with caplog.at_level(logging.WARNING, logger="vcnav"):
        sim = Simulation(_corridor(), "vcone", render="scan")
        sim.run(on_step=lambda record: None)
    assert "hold only the pixels" in caplog.text and sim.render == "scan"


# --------------------------------------------------------------------------- whole runs
@pytest.mark.slow
@pytest.mark.parametrize("planner", ["vcone", "vcone-modified"])
@pytest.mark.parametrize("name", builtin_names("scenario"))
def test_scan_only_runs_decide_as_full_frame_runs(name: str, planner: str) -> None:
    """Every built-in scenario, flown to its end on ``depth`` with full and with scan-only
    frames: the same trajectory (positions, headings, speeds, turn rates, modes, chosen
    cones) at every step, bit for bit, and the same summary."""
    sc = load_scenario(name)
    with limited_threads(Threads()):  # as batch runs fly (BLAS threads fight Open3D's)
        full = simulate(sc, planner, "depth", render="full")
        scan = simulate(sc, planner, "depth", render="scan")
    assert full.summary["render"] == "full" and scan.summary["render"] == "scan"
    for key, values in full.trajectory.items():
        np.testing.assert_array_equal(scan.trajectory[key], values, err_msg=key)
    drop = ("timing_ms", "render")
    assert {k: v for k, v in scan.summary.items() if k not in drop} == {
        k: v for k, v in full.summary.items() if k not in drop
    }
    assert full.summary["avoidance_steps"] > 0  # the run met its obstacles
