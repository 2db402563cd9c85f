"""Obstacle tracking from depth (vcnav_perception/prediction/tracking.py): one-view sphere
estimates,
the Kalman filter against the Riccati solution and the noise it assumes, association of
crossing obstacles, memory out of view, static surfaces, the tracked-pixel mask, the
metrics, and agreement of tracked predictions with the simulator's true motion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from helpers import tracks_snapshot
from scipy.linalg import solve_discrete_are
from scipy.spatial.transform import Rotation

from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.resources import resolve
from vcnav_perception.camera.frames import DepthFrame
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.rendering import DepthRenderer, render_depth
from vcnav_perception.camera.sensors import parse_sensor
from vcnav_perception.prediction.moving_spheres import (
    blocked_boundaries,
    oracle_spheres,
    spheres_from_tracks,
)
from vcnav_perception.prediction.tracking import (
    Tracker,
    TrackerConfig,
    TrackEvaluator,
    detect_obstacles,
    spheres_in_view,
    spheres_measured,
    tracked_pixels,
)
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.world.obstacles import (
    PRIMITIVES,
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Oscillation,
    Static,
    body_mesh,
    load_mesh,
    make_primitive,
)

VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
CONFIG = TrackerConfig()
DT = 0.1
RHO = 0.25


def _ball(name, center, radius, velocity=None):
    center = np.asarray(center, dtype=float)
    motion = (
        Static(center)
        if velocity is None
        else ConstantVelocity(center, np.asarray(velocity, float))
    )
    return Obstacle(name, body_mesh(make_primitive("sphere"), radius), motion, np.eye(3))


def _footprint(distance, config=CONFIG, camera=VGA):
    """Spacing of the tracker's decimated pixels at ``distance``, m."""
    return distance * config.stride / camera.fx


def _fly(tracker, obstacles, poses, times, *, noise=0.0, seed=0, evaluator=None, on_frame=None):
    """Render every frame, feed the tracker, score it; returns the last tracks."""
    renderer = DepthRenderer(obstacles, VGA)
    rng = np.random.default_rng(seed)
    tracks = None
    for pose, t in zip(poses, times, strict=True):
        depth = renderer.render(pose, t)
        if noise:
            hit = np.isfinite(depth)
            depth[hit] += rng.normal(0.0, noise, int(hit.sum())).astype(np.float32)
        tracks = tracker.update(DepthFrame(depth, VGA, pose, t))
        if evaluator is not None:
            c, r = obstacles.sphere_centers(t), obstacles.radii
            visible = spheres_in_view(c, r, VGA, pose, tracker.config.max_range)
            evaluator.update(tracks, c, obstacles.velocities(t), r, visible)
        if on_frame is not None:
            on_frame(t, pose, depth, tracks)
    return tracks


# --------------------------------------------------------------------------- one view
@pytest.mark.parametrize("distance", [3.0, 5.0, 8.0, 11.0])
@pytest.mark.parametrize("bearing_deg", [0.0, 15.0, 25.0])
@pytest.mark.parametrize("radius", [0.3, 0.9])
def test_sphere_seen_whole_is_estimated_within_a_pixel_footprint(distance, bearing_deg, radius):
    """A whole sphere in view: centre and radius within one decimated pixel's footprint
    ``d stride / f`` (the outline is only known to a pixel)."""
    b = np.radians(bearing_deg)
    center = distance * np.array([0.8 * np.sin(b), 0.6 * np.sin(b), np.cos(b)])
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # camera axes: x right, y down
    ball = _ball("o", pose[:3, :3] @ center, radius)
    depth = DepthRenderer(ObstacleSet([ball]), VGA).render(pose, 0.0)
    det = detect_obstacles(depth, VGA, pose)
    assert len(det) == 1
    assert not det.truncated[0] and not det.surface[0]
    tolerance = _footprint(distance)
    assert np.linalg.norm(det.centers[0] - ball.sphere_center(0.0)) <= tolerance
    assert abs(det.radii[0] - ball.radius) <= tolerance


def test_partial_views_are_marked_truncated():
    pose = np.eye(4)
    at_border = _ball("a", [3.2, 0.0, 4.0], 0.8)  # beyond the image's right edge
    hidden = _ball("b", [0.2, 0.0, 8.0], 0.8)  # behind the next one
    front = _ball("c", [-0.6, 0.0, 4.0], 0.6)
    depth = DepthRenderer(ObstacleSet([at_border, hidden, front]), VGA).render(pose, 0.0)
    det = detect_obstacles(depth, VGA, pose)
    order = np.argsort(det.centers[:, 0])
    assert len(det) == 3
    assert det.truncated[order].tolist() == [False, True, True]
    assert det.at_border[order].tolist() == [False, False, True]


def test_image_and_dbscan_segmentations_agree_on_separated_obstacles():
    pose = np.eye(4)
    balls = [_ball("a", [-1.5, 0.2, 5.0], 0.5), _ball("b", [1.0, -0.5, 6.0], 0.7),
             _ball("c", [0.2, 0.9, 9.0], 0.6)]  # fmt: skip
    depth = DepthRenderer(ObstacleSet(balls), VGA).render(pose, 0.0)
    found = {}
    for name in ("image", "dbscan"):
        det = detect_obstacles(depth, VGA, pose, config=TrackerConfig(segmentation=name))
        found[name] = det.centers[np.lexsort(det.centers.T)]
    assert len(found["image"]) == len(found["dbscan"]) == 3
    np.testing.assert_allclose(found["image"], found["dbscan"], atol=1e-9)


# --------------------------------------------------------------------------- the filter
def _cv_model(dt, q, sigma):
    f = np.array([[1.0, dt], [0.0, 1.0]])
    qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return f, qm, np.array([[sigma**2]])


def test_velocity_converges_within_the_filters_own_bound_derived_from_the_noise():
    """A sphere crossing at constant velocity, 2 cm depth noise. (1) The centre error of
    the detections is within the noise the filter assumes (``measurement_std``, per axis),
    so the filter's model is conservative; (2) its covariance converges to the steady state
    of the discrete Riccati equation for that model (computed independently by scipy);
    (3) from then on every velocity estimate is within 3 steady-state sigmas per axis.
    The range and shape terms of the measurement noise are off here: the Riccati solution
    is for one constant measurement variance (the ball's range changes during the flight,
    and the shape term follows each view's noisy points)."""
    config = TrackerConfig(max_speed=None, measurement_std_per_m2=0.0, elongation_std=0.0)
    velocity = np.array([0.0, -0.4, 0.05])
    ball = _ball("o", [6.0, 1.6, 5.0], 0.6, velocity)
    obstacles = ObstacleSet([ball])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    times = DT * np.arange(80)
    errors, velocity_errors = [], []

    def on_frame(t, _pose, _depth, tracks):
        det = tracker.detections
        assert det is not None and len(det) == 1 and not det.truncated[0]
        errors.append(det.centers[0] - ball.sphere_center(t))
        if t >= 3.0:
            velocity_errors.append(tracks.velocities[0] - velocity)

    tracker = Tracker(config)
    tracks = _fly(tracker, obstacles, [pose] * len(times), times, noise=0.02, on_frame=on_frame)
    assert np.std(errors, axis=0).max() <= config.measurement_std
    assert np.abs(np.mean(errors, axis=0)).max() <= config.measurement_std

    f, qm, r = _cv_model(DT, config.accel_psd, config.measurement_std)
    h = np.array([[1.0, 0.0]])
    prior = solve_discrete_are(f.T, h.T, qm, r)
    posterior = prior - prior @ h.T @ np.linalg.inv(h @ prior @ h.T + r) @ h @ prior
    assert len(tracks) == 1
    np.testing.assert_allclose(tracks.covariance[0], posterior, rtol=1e-3)
    sigma_v = np.sqrt(posterior[1, 1])
    assert sigma_v < 0.1  # a useful bound, not a vacuous one
    assert np.abs(velocity_errors).max() <= 3.0 * sigma_v


#: The noise settings before issue 20's item 6, whose sigmas were about twice the errors.
OLD_NOISE = {"measurement_std": 0.1, "measurement_std_per_m2": 0.0, "accel_psd": 0.01}


def _normalised_errors(config, motion, frames=120):
    """A 0.6 m ball moving by ``motion`` 8-10 m ahead of a camera, seen through the ``d435``
    sensor model: per-axis position and velocity errors of its track over their 1-sigma, on
    the frames from 2 s on that updated the confirmed track."""
    ball = Obstacle("o", body_mesh(make_primitive("sphere"), 0.6), motion, np.eye(3))
    renderer = DepthRenderer(ObstacleSet([ball]), VGA)
    sensor, rng = parse_sensor("d435"), np.random.default_rng(1)
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    tracker = Tracker(config)
    zp, zv = [], []
    for k in range(frames):
        t = DT * k
        depth, camera = sensor.apply(renderer.render(pose, t), VGA, rng)
        tracks = tracker.update(DepthFrame(depth, camera, pose, t))
        if t >= 2.0 and len(tracks) == 1 and tracks.confirmed[0] and tracks.seen[0]:
            zp.extend((tracks.positions[0] - ball.sphere_center(t)) / tracks.position_std[0])
            zv.extend((tracks.velocities[0] - motion.velocity(t)) / tracks.velocity_std[0])
    assert len(zv) >= 3 * (frames - 30)  # tracked on nearly every frame
    return np.abs(zp), np.abs(zv)


@pytest.mark.parametrize("noise", ["current", pytest.param("old", marks=pytest.mark.slow)])
def test_the_filters_sigmas_are_consistent_with_its_errors_through_d435(noise):
    """Consistency (issue 20, item 6): the reported sigmas neither dwarf the errors (the
    old settings: every error within 1 sigma, so the predicted extents were fat) nor
    understate them. A straight-line mover: its centre errors within 1 sigma on a share
    near the Gaussian 68 %, within 2 sigma on most frames. A mover swinging 1.2 m either
    side with a 24 s period (0.08 m/s^2 at the turns, what ``accel_psd`` is for): its
    velocity errors likewise. The old settings fail both (shares of 1.0)."""
    config = TrackerConfig(**(OLD_NOISE if noise == "old" else {}))
    straight = ConstantVelocity(np.array([8.0, 1.5, 5.0]), np.array([0.0, -0.25, 0.0]))
    swinging = Oscillation(np.array([9.0, 0.5, 5.0]), np.array([0.0, 1.2, 0.0]), 24.0)
    zp, _ = _normalised_errors(config, straight)
    _, zv = _normalised_errors(config, swinging)
    shares = [np.mean(zp <= 1.0), np.mean(zp <= 2.0), np.mean(zv <= 1.0), np.mean(zv <= 2.0)]
    consistent = 0.4 <= shares[0] <= 0.9 and shares[1] >= 0.8
    consistent &= 0.4 <= shares[2] <= 0.9 and 0.8 <= shares[3] <= 0.99
    assert consistent == (noise == "current"), shares


#: The generator's shapes (``vcnav generate --shapes``) that are no sphere: primitives and
#: built-in meshes. The shape term covers an elongated or holed outline, not a box's face or
#: corner nor the L-block's notch, whose centres are off by a tenth of their size while
#: their outlines are as wide as they are high (``elongation`` near 0; measured on the
#: crossings of ``_shape_errors`` without sensor noise: position NEES per axis 54 and 12
#: with the term, 66 and 33 without).
SHAPES = (
    pytest.param("box", marks=pytest.mark.xfail(strict=True, reason="no elongation")),
    "cylinder",
    "capsule",
    "rock.obj",
    pytest.param("l_block.glb", marks=pytest.mark.xfail(strict=True, reason="no elongation")),
    "ring.ply",
    "pillar.stl",
)


def _shape_errors(config, shape, sensor, seed):
    """One obstacle of ``shape`` (a random orientation and size, 0.8-1.8 m across)
    crossing 0.25-0.5 m/s sideways 8-10 m ahead of a camera that flies toward it at
    0.6 m/s (within the ``d435`` model's 10 m); per-axis position errors of its reported
    track nearest to it over their 1-sigma, on the frames that saw it."""
    rng = np.random.default_rng(seed)
    mesh = make_primitive(shape) if shape in PRIMITIVES else load_mesh(resolve("mesh", shape))
    rotation = Rotation.random(random_state=seed).as_matrix()
    side = rng.choice([-1.0, 1.0])
    start = np.array([rng.uniform(8.0, 10.0), 3.0 * side, 5.0 + rng.uniform(-0.5, 0.5)])
    velocity = np.array([rng.uniform(-0.1, 0.1), -side * rng.uniform(0.25, 0.5), 0.0])
    size = rng.uniform(0.8, 1.8) / np.max(mesh.extents)
    body = Obstacle("o", body_mesh(mesh, size), ConstantVelocity(start, velocity), rotation)
    renderer = DepthRenderer(ObstacleSet([body]), VGA)
    noise = parse_sensor(sensor) if sensor != "none" else None
    tracker = Tracker(config)
    z = []
    for k in range(80):
        t = DT * k
        pose = camera_pose([0.6 * t, 0.0, 5.0], [1.0, 0.0, 0.0])
        depth, camera = renderer.render(pose, t), VGA
        if noise is not None:
            depth, camera = noise.apply(depth, VGA, rng)
        tracks = tracker.update(DepthFrame(depth, camera, pose, t))
        rep = np.flatnonzero(tracks.reported & tracks.seen)
        gap = np.linalg.norm(tracks.positions[rep] - body.sphere_center(t), axis=1)
        if len(rep) and gap.min() <= 0.5 + body.radius:
            j = rep[np.argmin(gap)]
            z.extend((tracks.positions[j] - body.sphere_center(t)) / tracks.position_std[j])
    assert len(z) >= 3 * 30  # tracked on at least 30 of the 80 frames
    return np.abs(z)


@pytest.mark.slow
@pytest.mark.parametrize("sensor", ["none", "d435"])
@pytest.mark.parametrize("shape", SHAPES)
def test_position_sigmas_are_consistent_across_shapes(shape, sensor):
    """Consistency across the generator's shapes (issue 20: a ring crosser collided since
    the noise change, its position errors 5-11 sigmas). The centre of a view of a shape that
    is no sphere is off by a share of its extent, which the depth-noise terms do not cover:
    with the shape term of the measurement variance (``elongation_std``) the position errors
    of three crossings per shape lie within 1 sigma on 40-90 % of the frames (68 % when
    consistent) and within 2 sigma on at least 80 % (95 %), the criterion of the ``d435``
    test above; without it (the settings before) they do not, but for the capsule through
    ``d435``, whose centre is off the least (its rounded ends)."""
    shares = {}
    for name, config in (
        ("shape term", TrackerConfig()),
        ("no shape term", TrackerConfig(elongation_std=0.0)),
    ):
        z = np.concatenate([_shape_errors(config, shape, sensor, seed) for seed in range(3)])
        shares[name] = (float(np.mean(z <= 1.0)), float(np.mean(z <= 2.0)))
    consistent = {k: 0.4 <= a <= 0.9 and b >= 0.8 for k, (a, b) in shares.items()}
    assert consistent["shape term"], shares
    if (shape, sensor) != ("capsule", "d435"):  # 0.56 / 0.88 without the term, 0.89 / 0.97
        assert not consistent["no shape term"], shares


@pytest.mark.slow
def test_the_shape_term_leaves_a_sphere_alone():
    """A sphere's outline is as wide as it is high (within a decimated pixel): the shape
    term leaves its sigmas consistent with its errors, as without it."""
    for config in (TrackerConfig(), TrackerConfig(elongation_std=0.0)):
        z = np.concatenate([_shape_errors(config, "sphere", "none", seed) for seed in range(2)])
        assert np.mean(z <= 2.0) >= 0.95, config


def test_the_shape_term_grows_with_the_outline_s_elongation():
    """``measurement_variance``: the range terms plus ``(elongation_std elongation)^2``."""
    tracker = Tracker(TrackerConfig(elongation_std=0.5))
    base = tracker.measurement_variance([4.0, 4.0])
    var = tracker.measurement_variance([4.0, 4.0], [0.0, 0.4])
    np.testing.assert_allclose(var, base + np.array([0.0, 0.2**2]))
    pose = np.eye(4)
    ball = _ball("a", [0.0, 0.0, 6.0], 0.6)
    rod = Obstacle("r", body_mesh(make_primitive("box"), [1.6, 0.3, 0.3]), Static([2.0, 0, 8.0]),
                   np.eye(3))  # fmt: skip
    det = detect_obstacles(
        DepthRenderer(ObstacleSet([ball, rod]), VGA).render(pose, 0.0), VGA, pose
    )
    order = np.argsort(det.centers[:, 0])
    ball_e, rod_e = det.elongation[order]
    assert ball_e <= _footprint(6.0)  # as wide as high, within a decimated pixel
    assert rod_e >= 0.5  # 0.8 m against 0.15 m half-extents


def test_measurement_noise_grows_with_range_squared():
    config = TrackerConfig(measurement_std=0.05, measurement_std_per_m2=5e-4)
    var = Tracker(config).measurement_variance([0.0, 4.0, 10.0])
    np.testing.assert_allclose(var, 0.05**2 + (5e-4 * np.array([0.0, 16.0, 100.0])) ** 2)
    with pytest.raises(InputError, match="measurement_std_per_m2"):
        TrackerConfig(measurement_std_per_m2=-1.0)


def test_prediction_extrapolates_state_and_covariance():
    tracker = Tracker()
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    obstacles = ObstacleSet([_ball("o", [6.0, 1.0, 5.0], 0.5, [0.0, -0.3, 0.0])])
    tracks = _fly(tracker, obstacles, [pose] * 20, DT * np.arange(20))
    with pytest.raises(InputError, match="snapshot"):
        tracks.predicted(tracks.time - 0.1)
    later = tracks.predicted(tracks.time + 2.0)
    np.testing.assert_allclose(later.positions, tracks.positions + 2.0 * tracks.velocities)
    assert later.position_std[0] > tracks.position_std[0]
    assert later.velocity_std[0] > tracks.velocity_std[0]
    # a frame without an image only predicts
    blank = DepthFrame(None, VGA, pose, tracks.time + 2.0, error="unreadable")
    coasted = tracker.update(blank)
    np.testing.assert_allclose(coasted.positions, later.positions)
    np.testing.assert_allclose(coasted.covariance, later.covariance)


# --------------------------------------------------------------------------- association
@pytest.mark.parametrize(
    ("depth_a", "depth_b", "dz"),
    [(5.0, 8.0, 0.0), (6.0, 6.0, 0.75)],
    ids=["one-occludes-the-other", "side-by-side-merging-in-view"],
)
def test_crossing_obstacles_keep_their_ids(depth_a, depth_b, dz):
    """Two spheres crossing in front of a camera, one passing in front of the other or
    both at the same depth touching in the image: each keeps one track."""
    a = _ball("a", [depth_a, 2.0, 5.0], 0.4, [0.0, -0.4, 0.0])
    b = _ball("b", [depth_b, -2.0, 5.0 + dz], 0.4, [0.0, 0.4, 0.0])
    obstacles = ObstacleSet([a, b])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    times = DT * np.arange(101)
    evaluator = TrackEvaluator()
    tracks = _fly(Tracker(), obstacles, [pose] * len(times), times, evaluator=evaluator)
    m = evaluator.metrics()
    assert m.tracks == 2 and m.objects == 2
    assert m.id_switches == 0
    assert m.false_tracks == 0
    assert m.velocity_error_median is not None and m.velocity_error_median <= 0.05
    # after the crossing each track still moves the way its obstacle does
    order = np.argsort(tracks.positions[:, 1])
    assert tracks.velocities[order, 1].tolist() == pytest.approx([-0.4, 0.4], abs=0.1)


# --------------------------------------------------------------------------- lifecycle
def test_track_persists_out_of_view_then_expires():
    """A sphere leaves the field of view sideways: its track is kept, predicted forward
    within the velocity error times the elapsed time, for ``persist_time`` after it was
    last seen, then dropped."""
    config = TrackerConfig(persist_time=2.0)
    ball = _ball("o", [4.0, 0.0, 5.0], 0.4, [0.0, -0.8, 0.0])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    tracker = Tracker(config)
    history = []

    def on_frame(t, _pose, _depth, tracks):
        history.append((t, tracks))

    times = DT * np.arange(90)
    _fly(tracker, ObstacleSet([ball]), [pose] * len(times), times, on_frame=on_frame)
    last_seen = max(t for t, tr in history if len(tr) and tr.seen[0])
    assert 4.0 < last_seen < 6.0  # it left the view (43.5 deg half-angle: y < -4.3 m)
    at_exit = next(tr for t, tr in history if t == last_seen)
    v_err = np.linalg.norm(at_exit.velocities[0] - ball.motion.velocity(0.0))
    for t, tr in history:
        if last_seen < t <= last_seen + config.persist_time - 1e-9:
            assert len(tr) == 1 and not tr.seen[0]
            drift = np.linalg.norm(tr.positions[0] - ball.sphere_center(t))
            assert (
                drift
                <= np.linalg.norm(at_exit.positions[0] - ball.sphere_center(last_seen))
                + v_err * (t - last_seen)
                + 1e-9
            )
            assert len(spheres_from_tracks(tr, t)) == 1  # still predicted: the memory
        elif t > last_seen + config.persist_time + 1e-9:
            assert len(tr) == 0


@pytest.mark.parametrize(("goal_y", "kept"), [(-30.0, True), (30.0, False)])
def test_track_out_of_view_is_remembered_while_it_can_reach_the_way(goal_y, kept):
    """The memory rule (module docstring, step 7): the sphere leaves the view sideways at
    0.8 m/s. Toward a goal on the side it went (the vehicle, flying there at 0.8-1 m/s,
    would meet it) the track is kept beyond ``persist_time``; toward a goal on the other
    side (it has passed, moving off the way) it is dropped once ``persist_time`` is over."""
    from vcnav_perception.perception.predictive import GoalPath, reaching_path

    config = TrackerConfig(persist_time=2.0)
    ball = _ball("o", [4.0, 0.0, 5.0], 0.4, [0.0, -0.8, 0.0])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    path = GoalPath(np.array([4.0, goal_y, 5.0]), (1.0, 0.8), np.inf, 0.25)
    tracker = Tracker(config)
    renderer = DepthRenderer(ObstacleSet([ball]), VGA)
    history = []
    for t in DT * np.arange(110):
        frame = DepthFrame(renderer.render(pose, t), VGA, pose, t)
        tracks = tracker.update(frame, reaches_path=lambda tr: reaching_path(tr, pose[:3, 3], path))
        history.append((t, tracks))
    last_seen = max(t for t, tr in history if len(tr) and tr.seen[0])
    assert 4.0 < last_seen < 6.0
    late = [tr for t, tr in history if t > last_seen + config.persist_time + 1e-9]
    assert late  # the flight goes on past persist_time
    assert all(len(tr) == (1 if kept else 0) for tr in late)
    if kept:  # what is kept is the track the prediction uses, not a placeholder
        assert len(spheres_from_tracks(late[-1], late[-1].time)) == 1


def test_reaches_path_must_give_one_flag_per_track():
    tracker = Tracker(TrackerConfig(stride=8))
    ball = _ball("o", [4.0, 0.0, 5.0], 0.4)
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    depth = DepthRenderer(ObstacleSet([ball]), VGA).render(pose, 0.0)
    with pytest.raises(ValueError, match="reaches_path"):
        tracker.update(DepthFrame(depth, VGA, pose, 0.0), reaches_path=lambda tr: [True, True])


def test_coasting_track_stays_predicted_as_its_uncertainty_grows():
    """Regression: a track out of view coasts with a growing velocity uncertainty; it must
    stay in the prediction (with a growing extent), not drop out once that uncertainty
    passes the bar a *new* track's velocity must clear (found on ``rear_left_v050``)."""
    config = TrackerConfig(persist_time=4.0, accel_psd=0.05)
    ball = _ball("o", [4.0, 0.0, 5.0], 0.4, [0.0, -0.8, 0.0])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    tracker = Tracker(config)
    times = DT * np.arange(90)
    tracks = _fly(tracker, ObstacleSet([ball]), [pose] * len(times), times)
    assert len(tracks) == 1 and not tracks.seen[0] and tracks.velocity_known[0]
    assert tracks.velocity_std[0] > config.known_velocity_std
    spheres = spheres_from_tracks(tracks, tracks.time)
    assert len(spheres) == 1
    assert spheres.growth[0] == pytest.approx(2.0 * tracks.velocity_std[0])


def test_track_missed_in_view_is_dropped_quickly():
    config = TrackerConfig(miss_time=0.25, persist_time=5.0)
    ball = _ball("o", [5.0, 0.0, 5.0], 0.5, [0.0, 0.2, 0.0])
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    tracker = Tracker(config)
    _fly(tracker, ObstacleSet([ball]), [pose] * 10, DT * np.arange(10))
    empty = np.full(VGA.shape, np.inf, dtype=np.float32)
    alive = [len(tracker.update(DepthFrame(empty, VGA, pose, 0.9 + DT * k))) for k in range(1, 6)]
    assert alive == [1, 1, 0, 0, 0]  # dropped once unseen for more than miss_time


@pytest.mark.slow
def test_static_surfaces_do_not_become_tracks():
    """Ground and a wall seen from a UAV flying past them: surfaces, never tracked (what
    moves with the view of a wall is the window, not the wall). A sphere moving in front of
    the wall is tracked, with the right velocity."""
    ground = trimesh.creation.box(extents=(200.0, 200.0, 0.2)).apply_translation([0, 0, -0.1])
    wall = trimesh.creation.box(extents=(0.3, 200.0, 10.0)).apply_translation([16.0, 0, 5.0])
    ball = _ball("o", [10.0, 3.0, 3.0], 0.5, [0.0, -0.5, 0.0])
    tracker = Tracker(TrackerConfig(max_range=20.0))
    velocity = np.array([0.8, 0.3, 0.0])
    for k in range(30):
        t = DT * k
        pose = camera_pose(np.array([0.0, 0.0, 3.0]) + velocity * t, velocity)
        meshes = [ground, wall, ball.world_mesh(t)]
        tracks = tracker.update(DepthFrame(render_depth(meshes, VGA, pose), VGA, pose, t))
        det = tracker.detections
        assert det is not None
        not_ball = np.linalg.norm(det.centers - ball.sphere_center(t), axis=1) > 0.5
        assert np.count_nonzero(not_ball) >= 1 and det.surface[not_ball].all()
    assert np.count_nonzero(tracks.confirmed) == 1
    assert np.linalg.norm(tracks.positions[0] - ball.sphere_center(tracks.time)) < 0.15
    assert np.linalg.norm(tracks.velocities[0] - ball.motion.velocity(0.0)) < 0.1


# --------------------------------------------------------------------------- outputs
def test_tracked_pixels_are_the_obstacles_pixels():
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    ball = _ball("o", [4.0, 0.5, 5.0], 0.7)
    wall = trimesh.creation.box(extents=(0.2, 40.0, 40.0)).apply_translation([9.0, 0.0, 5.0])
    depth = render_depth([ball.world_mesh(0.0), wall], VGA, pose)
    alone = render_depth([ball.world_mesh(0.0)], VGA, pose)
    mine = np.isfinite(alone) & (alone <= depth + 1e-4)
    mask = tracked_pixels(depth, VGA, pose, [ball.sphere_center(0.0)], [ball.radius + 0.01])
    np.testing.assert_array_equal(mask, mine)
    near = tracked_pixels(depth, VGA, pose, [ball.sphere_center(0.0)], [ball.radius + 0.01],
                          max_depth=3.6)  # fmt: skip
    assert 0 < near.sum() < mine.sum() and not np.any(near & ~mine)


def test_tracked_pixels_are_the_per_pixel_test_of_the_whole_image():
    """Each sphere's window is tested pixel by pixel on the few pixels within its depth span
    (gathered) or on the whole window when they are most of it: either way the mask is,
    bit for bit, the test of every pixel of the image against every sphere (a ball filling
    its window, one mostly behind a nearer box, one past the reach), through the d435 model."""
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    balls = [_ball("a", [3.0, 0.6, 5.0], 0.8), _ball("b", [6.0, -1.2, 5.2], 0.6),
             _ball("c", [9.0, 1.5, 5.0], 0.5)]  # fmt: skip
    box = trimesh.creation.box(extents=(0.2, 1.4, 1.4)).apply_translation([4.5, -0.9, 5.1])
    clean = render_depth([b.world_mesh(0.0) for b in balls] + [box], VGA, pose)
    depth = parse_sensor("d435").apply(clean, VGA, 3)[0]
    centers = np.array([b.sphere_center(0.0) for b in balls])
    radii = np.array([b.radius + 0.05 for b in balls])
    cam = (centers - pose[:3, 3]) @ pose[:3, :3]
    xs, ys = VGA.pixel_rays[0, :, 0], VGA.pixel_rays[:, 0, 1]
    for max_depth in (np.inf, 7.0):
        want = np.zeros(VGA.shape, dtype=bool)
        for (x, y, zc), r in zip(cam, radii, strict=True):
            zz = depth.astype(np.float64)
            with np.errstate(invalid="ignore"):
                near = (depth <= min(max_depth, zc + r)) & (depth >= zc - r)
                gap = (xs[None, :] * zz - x) ** 2 + (ys[:, None] * zz - y) ** 2 + (zz - zc) ** 2
            want |= near & (gap <= r**2)
        got = tracked_pixels(depth, VGA, pose, centers, radii, max_depth=max_depth)
        np.testing.assert_array_equal(got, want)
        assert want.sum() > 1000


def test_spheres_measured_are_in_view_and_not_hidden():
    # a ball in the open, one hidden behind a box, one behind the camera, one beyond range
    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    seen = _ball("seen", [6.0, 1.5, 5.0], 0.5)
    hidden = _ball("hidden", [8.0, -1.5, 5.0], 0.5)
    box = trimesh.creation.box(extents=(0.2, 2.0, 2.0)).apply_translation([4.0, -0.75, 5.0])
    behind = _ball("behind", [-3.0, 0.0, 5.0], 0.5)
    far = _ball("far", [11.0, 2.0, 5.0], 0.5)
    balls = [seen, hidden, behind, far]
    depth = render_depth([b.world_mesh(0.0) for b in balls] + [box], VGA, pose)
    centers = [b.sphere_center(0.0) for b in balls]
    radii = [b.radius + 0.01 for b in balls]
    frustum = spheres_in_view(centers, radii, VGA, pose, max_range=10.0)
    assert frustum.tolist() == [True, True, False, False]
    measured = spheres_measured(depth, VGA, pose, centers, radii, max_range=10.0)
    assert measured.tolist() == [True, False, False, False]
    # nothing measured at all (an image of dropouts): nothing in view
    blank = np.full(VGA.shape, np.nan, dtype=np.float32)
    assert not spheres_measured(blank, VGA, pose, centers, radii, max_range=10.0).any()


def test_evaluator_counts_switches_false_tracks_and_misses():
    def snapshot(t, ids, positions):
        return tracks_snapshot(t, positions, ids=ids)

    truth = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    ev = TrackEvaluator(match_distance=0.5)
    frames = [
        snapshot(0.0, [1], [[0.1, 0.0, 0.0]]),  # object 1 visible, not tracked: missed
        snapshot(0.1, [1, 2], [[0.1, 0.0, 0.0], [10.0, 0.2, 0.0]]),
        snapshot(0.2, [3, 2], [[0.0, 0.1, 0.0], [10.0, 0.1, 0.0]]),  # object 0: 1 -> 3
        snapshot(0.3, [3, 2, 4], [[0.0, 0.1, 0.0], [10.0, 0.1, 0.0], [5.0, 0.0, 0.0]]),
    ]
    for tracks in frames:
        ev.update(tracks, truth, np.zeros((2, 3)), [1.0, 1.0], visible=[True, True])
    m = ev.metrics()
    assert (m.frames, m.tracks, m.objects, m.matches) == (4, 4, 2, 7)
    assert (m.id_switches, m.false_tracks, m.missed) == (1, 1, 1)
    assert m.position_error_median == pytest.approx(0.1)


# --------------------------------------------------------------------------- oracle vs tracked
@pytest.mark.slow
def test_tracked_predictions_agree_with_the_true_motion_on_a_rendered_flight():
    """A UAV flies straight at 0.8 m/s while a sphere crosses 2.5 m ahead of it; every
    frame (once a track's velocity is known) the predictive test runs on the tracks, built
    from the rendered depth alone, and on the simulator's true motion (the oracle). The
    estimates themselves (``n_sigma = 0``) agree with the truth on nearly every boundary;
    with the default uncertainty inflation the tracked test is conservative: it never frees
    a boundary the true motion blocks."""
    cones = VisionCones()
    speed = 0.8
    heading = np.array([1.0, 0.0, 0.0])
    ball = _ball("o", [9.5, 4.0, 5.0], 0.9, [0.0, -0.4, 0.0])
    obstacles = ObstacleSet([ball])
    times = DT * np.arange(130)
    poses = [camera_pose(np.array([0.0, 0.0, 5.0]) + speed * t * heading, heading) for t in times]
    counts = {"boundaries": 0, "blocked": 0, "agree": 0, "missed": 0, "missed_inflated": 0}

    def on_frame(t, pose, _depth, tracks):
        if not np.any(tracks.confirmed & tracks.velocity_known):
            return
        apex, frame = pose[:3, 3], cone_frame(heading)
        oracle = oracle_spheres(obstacles, t, horizon=cones.max_length / speed)
        truth = blocked_boundaries(cones, frame, apex, speed, oracle, RHO)
        estimate = spheres_from_tracks(tracks, t, n_sigma=0.0)
        plain = blocked_boundaries(cones, frame, apex, speed, estimate, RHO)
        inflated = blocked_boundaries(
            cones, frame, apex, speed, spheres_from_tracks(tracks, t), RHO
        )
        counts["boundaries"] += truth.size
        counts["blocked"] += int(np.count_nonzero(truth))
        counts["agree"] += int(np.count_nonzero(plain == truth))
        counts["missed"] += int(np.count_nonzero(truth & ~plain))
        counts["missed_inflated"] += int(np.count_nonzero(truth & ~inflated))

    _fly(Tracker(TrackerConfig(max_speed=0.5)), obstacles, poses, times, on_frame=on_frame)
    n = counts["boundaries"]
    assert n >= 100 * cones.count * cones.boundaries  # 100 frames or more were compared
    assert counts["blocked"] > 0.2 * n  # the obstacle does matter
    assert counts["agree"] >= 0.95 * n
    assert counts["missed"] <= 0.005 * n
    assert counts["missed_inflated"] == 0


# --------------------------------------------------------------------------- bad input
def test_bad_frames_and_config_name_the_problem():
    tracker = Tracker()
    depth = np.full(VGA.shape, np.inf, dtype=np.float32)
    with pytest.raises(InputError, match="pose"):
        tracker.update(DepthFrame(depth, VGA, None, 0.0))
    with pytest.raises(InputError, match="timestamp"):
        tracker.update(DepthFrame(depth, VGA, np.eye(4), None))
    tracker.update(DepthFrame(depth, VGA, np.eye(4), 1.0))
    with pytest.raises(InputError, match="time order"):
        tracker.update(DepthFrame(depth, VGA, np.eye(4), 0.5))
    with pytest.raises(InputError, match="depth"):
        tracker.update(DepthFrame(depth[:10], VGA, np.eye(4), 2.0))
    with pytest.raises(InputError, match="DepthFrame"):
        tracker.update(depth)  # type: ignore[arg-type]
    for field, value in [("stride", 0), ("segmentation", "kmeans"), ("gate", 0.0),
                         ("min_range", 20.0), ("max_speed", -1.0)]:  # fmt: skip
        with pytest.raises(InputError, match=field):
            dataclasses.replace(CONFIG, **{field: value})


# --------------------------------------------------------------------------- measurement harness
def test_tracking_probe_reports_metrics_and_agreement():
    from vcnav_perception.bench.tracking import measure_tracking
    from vcnav_perception.scenario import load_scenario

    scenario = load_scenario("single_crossing").with_overrides(duration=3.0)
    (row,) = measure_tracking([scenario])
    assert row["frames"] == 30 and row["tracks"] == 1 and row["id_switches"] == 0
    assert row["velocity_error_median"] < 0.1
    assert row["oracle_only"] == 0.0
    assert 0.9 <= row["agreement"] <= 1.0


def test_a_ring_seen_through_its_hole_is_not_missed():
    """Regression (held-out ``gen-s1-e00070``): the camera sees through the centre of a
    ring's covering sphere while it sees the ring around it; that is no miss. An empty view
    where the track should be still is one."""
    from vcnav_perception.prediction.tracking import _seen_through

    pose = camera_pose([0.0, 0.0, 5.0], [1.0, 0.0, 0.0])
    ring = trimesh.creation.torus(major_radius=0.7, minor_radius=0.15)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    ring.apply_translation([4.0, 0.0, 5.0])  # face-on to the camera
    depth = render_depth([ring], VGA, pose)
    centre, radius = np.array([[4.0, 0.0, 5.0]]), np.array([0.9])
    (u, v), _ = VGA.project((centre[0] - pose[:3, 3]) @ pose[:3, :3])
    assert np.isinf(depth[round(v), round(u)])  # the centre pixel sees through the hole
    assert not _seen_through(centre, radius, VGA, pose, depth, CONFIG)[0]
    empty = np.full(VGA.shape, np.inf, dtype=np.float32)
    assert _seen_through(centre, radius, VGA, pose, empty, CONFIG)[0]
    unknown = np.full(VGA.shape, np.nan, dtype=np.float32)
    assert not _seen_through(centre, radius, VGA, pose, unknown, CONFIG)[0]
