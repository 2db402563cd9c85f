"""Tracking in a real world (issue 20): the tracker's measurements through the sensor
models (noise, holes), static structure as background, moving-only scoring, and the
tracker's own report of a blind run."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from helpers import tracks_snapshot

from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.frames import DepthFrame
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.rendering import render_depth
from vcnav_perception.camera.sensors import parse_sensor
from vcnav_perception.prediction.moving_spheres import spheres_from_tracks
from vcnav_perception.prediction.tracking import (
    Tracker,
    TrackerConfig,
    TrackEvaluator,
    decimate_depth,
    detect_obstacles,
)
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    Static,
    body_mesh,
    make_primitive,
)

VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
DT = 0.1


def _ball(center, radius, velocity=None):
    center = np.asarray(center, dtype=float)
    motion = Static(center) if velocity is None else ConstantVelocity(center, np.asarray(velocity))
    return Obstacle("o", body_mesh(make_primitive("sphere"), radius), motion, np.eye(3))


def test_decimation_fills_holes_ignores_lone_far_samples_and_keeps_the_near_side_of_edges():
    depth = np.full((8, 8), 5.0, dtype=np.float32)
    depth[0, 0] = np.nan  # one hole in block (0, 0): the block keeps its depth
    depth[4:8, 4:8] = np.nan  # block (1, 1) all invalid: unknown
    depth[0:4, 4:8] = np.inf
    depth[0, 4] = 3.0  # one near sample among no-returns: background
    depth[4:8, 0:4] = 9.0
    depth[4, 0] = depth[4, 2] = 2.0  # an edge: two samples at 2 m, two at 9 m
    z, valid, unknown = decimate_depth(depth, 4)
    assert z.shape == (2, 2)
    assert valid[0, 0] and z[0, 0] == pytest.approx(5.0)
    assert unknown[1, 1] and not valid[1, 1]
    assert not valid[0, 1] and not unknown[0, 1] and np.isinf(z[0, 1])
    assert valid[1, 0] and z[1, 0] == pytest.approx(2.0)


def _decimated_by_sorting(depth, cfg):
    """Step 1 of the tracking module's docstring written out block by block: the four
    samples sorted, the median of the near ones (the nearer side of an edge)."""
    s = cfg.stride
    h, w = -(-depth.shape[0] // s), -(-depth.shape[1] // s)
    padded = np.full((h * s, w * s), np.nan, dtype=depth.dtype)
    padded[: depth.shape[0], : depth.shape[1]] = depth
    samples = np.stack([padded[a::s, b::s] for a in (0, s // 2) for b in (0, s // 2)])
    with np.errstate(invalid="ignore"):
        far = samples > cfg.max_range
        near = (samples >= cfg.min_range) & ~far
    n_near, n_far = near.sum(axis=0), far.sum(axis=0)
    n_unknown = len(samples) - n_near - n_far
    valid = (n_near >= 1) & (n_near >= n_far)
    unknown = ~valid & (n_unknown > n_far)
    z = np.where(unknown, np.nan, np.inf)
    ordered = np.sort(np.where(near, samples, np.inf), axis=0)
    a, b, c = (ordered[i].astype(np.float64) for i in range(3))

    def joined(lo, hi):
        with np.errstate(invalid="ignore"):
            return hi - lo <= cfg.depth_jump + cfg.depth_jump_ratio * lo

    median = {1: a, 2: np.where(joined(a, b), 0.5 * (a + b), a), 3: b,
              4: np.where(joined(b, c), 0.5 * (b + c), b)}  # fmt: skip
    for count, value in median.items():
        pick = valid & (n_near == count)
        z[pick] = value[pick]
    return z, valid, unknown


@pytest.mark.parametrize("sensor", ["none", "d435", "d435+dropout:0.02", "kinect_v1"])
def test_decimation_is_the_block_median_wherever_the_obstacles_are(sensor):
    """The decimation computes its medians on the near blocks' bounding box only: the same
    values, bit for bit, as the block-by-block median of the whole image; for one obstacle
    against the sky (a small box), a floor filling the image's lower part (a wide one),
    nothing in view (no box), and an image whose size is not a multiple of the stride."""
    pose = camera_pose([0.0, 0.0, 2.0], [1.0, 0.0, 0.0])
    floor = trimesh.creation.box(extents=(40.0, 40.0, 0.1))
    scenes = {
        "ball": [_ball([6.0, 1.0, 2.5], 0.6).world_mesh(0.0)],
        "floor": [floor, _ball([5.0, -1.0, 2.0], 0.5).world_mesh(0.0)],
        "sky": [_ball([-6.0, 0.0, 2.0], 0.5).world_mesh(0.0)],  # behind the camera
    }
    cfg = TrackerConfig()
    valid_blocks = []
    for name, meshes in scenes.items():
        clean = render_depth(meshes, VGA, pose)
        depth = clean if sensor == "none" else parse_sensor(sensor).apply(clean, VGA, 7)[0]
        for image in (depth, depth[:, :-3]):
            got = decimate_depth(image, cfg.stride, cfg)
            want = _decimated_by_sorting(image, cfg)
            for g, w in zip(got, want, strict=True):
                assert g.shape == w.shape and np.array_equal(g, w, equal_nan=True), name
            valid_blocks.append(int(np.count_nonzero(got[1])))
    assert min(valid_blocks) == 0 and max(valid_blocks) >= 1000  # no box, and a wide one


@pytest.mark.parametrize("sensor", ["d435", "d435+dropout:0.02", "d435+dropout:0.05"])
def test_a_sphere_through_the_sensor_is_one_whole_cluster_with_its_centre(sensor):
    """A 0.9 m sphere 5 m ahead through the d435 model, with 0-5 % dropout: one cluster,
    not cut (holes of single pixels are not the object's outline), centre within 0.1 m."""
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    ball = _ball([0.4, -0.2, 5.0], 0.9)
    clean = render_depth([ball.world_mesh(0.0)], VGA, pose)
    errors = []
    for seed in range(5):
        depth, _ = parse_sensor(sensor).apply(clean, VGA, seed)
        det = detect_obstacles(depth, VGA, pose)
        objects = np.flatnonzero(~det.surface)
        assert len(objects) == 1 and not det.truncated[objects[0]]
        errors.append(np.linalg.norm(det.centers[objects[0]] - ball.sphere_center(0.0)))
    assert max(errors) <= 0.1


def test_a_far_sphere_through_noise_is_not_cut_by_its_own_noise_fragments():
    """A 0.9 m sphere 9.5 m ahead through ``d435+dropout:0.02`` (0.34 m axial noise per
    pixel there): the few blocks that noise splits off its limb are too small to be a
    cluster, so they are no occluder and the view stays whole (before: 6 of 12 seeds cut,
    so the view could not make the velocity known). An occluder that is a cluster still
    cuts (``test_partial_views_are_marked_truncated``)."""
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    clean = render_depth([_ball([0.4, -0.2, 9.5], 0.9).world_mesh(0.0)], VGA, pose)
    for seed in range(12):
        depth, _ = parse_sensor("d435+dropout:0.02").apply(clean, VGA, seed)
        det = detect_obstacles(depth, VGA, pose)
        objects = np.flatnonzero(~det.surface)
        assert len(objects) == 1 and not det.truncated[objects[0]], seed


def test_a_sphere_reaching_beyond_the_sensors_range_is_cut_there_when_the_range_is_given():
    """A 0.9 m sphere whose centre is 10.3 m ahead through ``d435`` (range 10 m): only its
    front cap is measured. With ``range_limit=10`` the view is cut by the limits of the view
    (``truncated`` and ``at_border``: it starts no track); by default (no range given) it is
    taken whole, and so is the same sphere well inside the range with the range given."""
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    cut = TrackerConfig(range_limit=10.0)
    for z, config, expected in ((10.3, cut, True), (10.3, None, False), (7.0, cut, False)):
        clean = render_depth([_ball([0.4, -0.2, z], 0.9).world_mesh(0.0)], VGA, pose)
        depth, _ = parse_sensor("d435").apply(clean, VGA, 0)
        det = detect_obstacles(depth, VGA, pose, config=config)
        objects = np.flatnonzero(~det.surface)
        assert len(objects) == 1
        assert bool(det.truncated[objects[0]]) is expected, (z, config)
        assert bool(det.at_border[objects[0]]) is expected, (z, config)
    with pytest.raises(InputError, match="range_limit"):
        TrackerConfig(range_limit=float("nan"))


def _fly_past(meshes_at, sensor, seconds=4.0, config=None):
    """A UAV flying +x at 0.8 m/s, 2 m above the floor; returns the tracker and snapshots."""
    tracker = Tracker(config or TrackerConfig(max_speed=0.5))
    model = parse_sensor(sensor)
    snapshots = []
    for k in range(int(seconds / DT)):
        t = DT * k
        pose = camera_pose([0.8 * t, 0.0, 2.0], [1.0, 0.0, 0.0])
        depth, _ = model.apply(render_depth(meshes_at(t), VGA, pose), VGA, k)
        snapshots.append(tracker.update(DepthFrame(depth, VGA, pose, t)))
    return tracker, snapshots


FLOOR = trimesh.creation.box(extents=(60.0, 30.0, 0.2)).apply_translation([15.0, 0.0, -0.1])
WALL = trimesh.creation.box(extents=(60.0, 0.2, 4.0)).apply_translation([15.0, 8.1, 2.0])


@pytest.mark.slow
def test_a_crosser_over_a_floor_is_confirmed_through_dropout_and_the_structure_is_not():
    """A sphere crossing 6 m ahead over a floor beside a wall, through d435 with 2 %
    dropout: from 1.5 s on every frame has exactly one moving track, on the sphere, with
    the velocity within 0.25 m/s; the floor and the wall never are moving tracks."""
    ball = _ball([7.0, 2.5, 2.0], 0.9, [0.0, -0.4, 0.0])
    pillar = trimesh.creation.cylinder(radius=0.3, height=4.0).apply_translation([9.0, -3.0, 2.0])
    tracker, snapshots = _fly_past(
        lambda t: [FLOOR, WALL, pillar, ball.world_mesh(t)], "d435+dropout:0.02"
    )
    for tracks in snapshots[15:]:
        moving = np.flatnonzero(tracks.moving)
        assert len(moving) == 1
        t = tracks.time
        assert np.linalg.norm(tracks.positions[moving[0]] - ball.sphere_center(t)) <= 0.2
        assert np.linalg.norm(tracks.velocities[moving[0]] - ball.motion.velocity(t)) <= 0.25
    health = tracker.health.as_dict()
    assert health["moving_track_share"] >= 0.6 and not health["degraded"]


@pytest.mark.slow
def test_static_objects_are_confirmed_but_never_moving_nor_predicted():
    """Boxes and a sphere standing still (not touching the floor) while the UAV flies past
    them through d435: they are tracked (so they start nothing new) but never reported
    moving, and the prediction gets nothing from them (they stay in the instantaneous
    test)."""
    box = trimesh.creation.box(extents=(0.8, 0.8, 0.8)).apply_translation([8.0, 1.5, 2.5])
    still = _ball([10.0, -1.2, 1.8], 0.6)
    _, snapshots = _fly_past(lambda t: [box, still.world_mesh(t)], "d435", seconds=5.0)
    assert np.any(snapshots[-1].confirmed)
    for tracks in snapshots:
        assert not np.any(tracks.moving)
        assert len(spheres_from_tracks(tracks, tracks.time)) == 0


def _snapshot(t, positions, moving):
    return tracks_snapshot(t, positions, moving=moving)


def test_evaluator_scores_moving_obstacles_and_counts_tracks_on_structure_as_false():
    truth = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])  # a mover and a pillar
    ev = TrackEvaluator()
    # frame 0: a moving track on the mover, one on the pillar (false), a static one (ignored)
    ev.update(
        _snapshot(0.0, [[0.1, 0, 0], [5.0, 0, 0], [5.0, 0.1, 0]], [True, True, False]),
        truth, np.zeros((2, 3)), [1.0, 1.0], visible=[True, True], moving=[True, False],
    )  # fmt: skip
    # frame 1: nothing reported: the mover (in view) is missed, the pillar is not an object
    ev.update(
        _snapshot(0.1, [[5.0, 0, 0]], [False]),
        truth, np.zeros((2, 3)), [1.0, 1.0], visible=[True, True], moving=[True, False],
    )  # fmt: skip
    m = ev.metrics()
    assert (m.objects, m.matches, m.false_tracks, m.false_track_ids) == (1, 1, 1, 1)
    assert (m.missed, m.in_view, m.tracked_in_view_share) == (1, 2, 0.5)
    assert m.position_error_median == pytest.approx(0.1)
    # both frames are the start of the mover's spell in view (entry_frames 2 by default)
    assert (m.in_view_on_entry, m.missed_on_entry, m.tracked_after_entry_share) == (2, 1, None)


def test_evaluator_counts_the_first_frames_of_each_spell_in_view_apart():
    """A mover in view on frames 0-4, hidden on 5, in view again on 6-9, with a track on
    frames 3-4 and 8-9 only: 9 frames in view, 5 missed, 4 of them on the first two frames
    of a spell (0, 1 and 6, 7); of the other 5 frames in view one (2) is missed."""
    ev = TrackEvaluator(entry_frames=2)
    truth = np.zeros((1, 3))
    for k in range(10):
        tracked = k in (3, 4, 8, 9)
        snapshot = _snapshot(
            0.1 * k, [[0.0, 0.0, 0.0]] if tracked else np.zeros((0, 3)), [True] * tracked
        )
        ev.update(snapshot, truth, np.zeros((1, 3)), [1.0], visible=[k != 5])
    m = ev.metrics()
    assert (m.in_view, m.missed) == (9, 5)
    assert (m.in_view_on_entry, m.missed_on_entry) == (4, 4)
    assert m.tracked_after_entry_share == pytest.approx(1.0 - 1 / 5)
    assert m.tracked_in_view_share == pytest.approx(4 / 9, abs=1e-4)


def test_health_says_when_near_objects_are_never_confirmed():
    """A sphere 4 m away with a blank band across its middle (an unknown stripe: each
    half is cut by it and starts no track): blind on every frame after the confirmation
    delay, degraded, with the reason and the setting that helps; the same sphere whole is
    healthy, and so is one cut only by the image border (an object entering, leaving or
    abeam is cut there by design)."""
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    r = pose[:3, :3]  # camera axes: x right, y down
    edge = 4.0 * VGA.cx / VGA.fx  # the image's right border at 4 m
    reports = []
    for x, band in ((0.0, True), (0.0, False), (edge, False)):
        ball = _ball(r @ [x, 0.0, 4.0], 0.6, r @ [0.0, 0.3, 0.0])
        tracker = Tracker()
        for k in range(30):
            t = DT * k
            depth = render_depth([ball.world_mesh(t)], VGA, pose)
            if band:
                row = round(VGA.cy + VGA.fy * 0.3 * t / 4.0)  # the sphere's middle row
                depth[row - 8 : row + 8, :] = np.nan
            tracker.update(DepthFrame(depth, VGA, pose, t))
        reports.append(tracker.health.as_dict())
    blind, healthy, abeam = reports
    assert blind["degraded"] and blind["moving_track_share"] == 0
    assert blind["blind_frames"] == 30 - TrackerConfig().confirm_hits
    assert "no confirmed track" in blind["reason"] and "cut" in blind["reason"]
    assert blind["hint"]
    assert not healthy["degraded"] and healthy["moving_track_share"] > 0.5
    assert healthy["blind_frames"] == 0
    assert not abeam["degraded"] and abeam["blind_frames"] == 0
