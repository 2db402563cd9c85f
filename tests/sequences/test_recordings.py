"""Third-party recordings read right: the one pose check (near-rigid poses repaired and
counted, the rest refused naming file and frame), the readers' choices (Redwood's
trajectory.log, depth images in a mixed folder, each format's depth scale), and what the
defaults mean on a real scene."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers import run_cli, shared_depth

from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.depth_io import write_depth_png
from vcnav_perception.camera.pinhole import PinholeCamera
from vcnav_perception.camera.poses import POSE_TOLERANCE, PoseRepairs, rigid_pose, unit_quaternion
from vcnav_perception.camera.rendering import check_pose, render_depth
from vcnav_perception.sequences import iter_sequence, open_sequence
from vcnav_perception.sequences.base import read_pose_file

CAM = PinholeCamera(80, 60, 60.0, 60.0, 39.5, 29.5)
INTRINSICS = "60,60,39.5,29.5"
#: Camera looking along +x (z_cam = +x_world, x_cam = -y_world, y_cam = -z_world).
LOOK_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
SHARED = shared_depth()
needs_shared = pytest.mark.skipif(SHARED is None, reason="../shared/data/depth is not here")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _near_rigid(rng: np.random.Generator, error: float) -> np.ndarray:
    """A rotation perturbed so that ``max |R^T R - I|`` is about ``error`` (as a dataset
    storing rotations with 4 decimals gives)."""
    r = LOOK_X + rng.uniform(-1.0, 1.0, (3, 3)) * error / 2.0
    return r


# --------------------------------------------------------------------------- the check
def test_near_rigid_pose_is_reorthonormalised_and_counted():
    rng = np.random.default_rng(0)
    pose = np.eye(4)
    pose[:3, :3] = _near_rigid(rng, 1.2e-4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    r = pose[:3, :3]
    assert 1e-5 < np.max(np.abs(r.T @ r - np.eye(3))) < POSE_TOLERANCE
    fixed, repaired = rigid_pose(pose)
    assert repaired
    np.testing.assert_allclose(fixed[:3, :3].T @ fixed[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(fixed[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(fixed[:3, 3], pose[:3, 3])
    # the nearest rotation: within the perturbation of the input
    assert np.max(np.abs(fixed[:3, :3] - r)) < 2e-4
    exact, again = rigid_pose(fixed)
    assert not again and np.array_equal(exact, fixed)
    repairs = PoseRepairs()
    repairs.pose(pose)
    repairs.pose(fixed)
    assert (repairs.checked, repairs.repaired) == (2, 1)
    # the renderer's check is the same one
    np.testing.assert_array_equal(check_pose(pose), fixed)


def _bad_poses() -> dict[str, np.ndarray]:
    base = np.eye(4)
    base[:3, :3] = LOOK_X
    scaled = base.copy()
    scaled[:3, :3] *= 2.0
    sheared = base.copy()
    sheared[:3, :3] = LOOK_X @ np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    reflection = base.copy()
    reflection[:3, 0] *= -1.0
    zero = base.copy()
    zero[:3, :3] = 0.0
    bottom = base.copy()
    bottom[3] = [0.0, 0.0, 1.0, 1.0]
    nan = base.copy()
    nan[0, 3] = np.nan
    just_beyond = base.copy()
    just_beyond[:3, :3] = LOOK_X * (1.0 + 1.5 * POSE_TOLERANCE)
    return {
        "scaled x2": scaled,
        "sheared": sheared,
        "reflection": reflection,
        "zero rotation": zero,
        "bottom row": bottom,
        "non-finite": nan,
        "just beyond the tolerance": just_beyond,
    }


@pytest.mark.parametrize("name", list(_bad_poses()))
def test_non_rigid_poses_are_refused_naming_file_and_frame(name):
    pose = _bad_poses()[name]
    with pytest.raises(InputError) as err:
        rigid_pose(pose, file="seq/frame-000007.pose.txt", frame=7)
    text = str(err.value)
    assert text.startswith("seq/frame-000007.pose.txt: frame 7")
    expected = {
        "scaled x2": "not a rotation",
        "sheared": "not a rotation",
        "reflection": "reflection (det R < 0)",
        "zero rotation": "singular",
        "bottom row": "bottom row must be 0 0 0 1",
        "non-finite": "non-finite",
        "just beyond the tolerance": "not a rotation",
    }[name]
    assert expected in text


def test_quaternions_near_unit_are_normalised_far_ones_refused(tmp_path):
    q, repaired = unit_quaternion([0.0, 0.0, 0.0, 1.0004])
    assert repaired and np.allclose(q, [0, 0, 0, 1])
    assert not unit_quaternion([0.0, 0.0, 0.0, 1.0])[1]
    path = tmp_path / "groundtruth.txt"
    lines = ["1.0 0 0 0 0 0 0 1", "2.0 0 0 0 0 0 0.7071 0.7071", "3.0 0 0 0 0 0 0 1"]
    path.write_text("\n".join(lines) + "\n")
    track = read_pose_file(path)
    assert (track.repairs.checked, track.repairs.repaired) == (3, 1)  # 0.7071: norm 0.99999
    np.testing.assert_allclose(np.linalg.norm(track.quaternions, axis=1), 1.0)
    lines[2] = "3.0 0 0 0 0 0 0 2"  # a quaternion of norm 2: not a rotation as written
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"groundtruth.txt: line 3: quaternion norm is 2"):
        read_pose_file(path)
    listed = tmp_path / "pose.txt"
    listed.write_text("0 0 0 0 0 0 1\n0 0 0 0 0 0 0.5\n")
    with pytest.raises(InputError, match=r"pose.txt: line 2 \(frame 1\): quaternion norm is 0.5"):
        read_pose_file(listed)


# --------------------------------------------------------------------------- 7-Scenes-like
def _room() -> list[trimesh.Trimesh]:
    """A wall 2.5 m ahead of the camera path, a floor and a box on it."""
    wall = trimesh.creation.box((0.2, 8.0, 4.0))
    wall.apply_translation((3.5, 0.0, 1.0))
    floor = trimesh.creation.box((8.0, 8.0, 0.2))
    floor.apply_translation((2.0, 0.0, -0.6))
    crate = trimesh.creation.box((0.4, 0.4, 0.4))
    crate.apply_translation((2.0, 0.3, -0.3))
    return [wall, floor, crate]


def write_near_rigid_7scenes(folder: Path, *, broken: int | None = None) -> list[int]:
    """frame-*.depth.png (mm) rendered from exact poses, pose files written with a 1e-4
    orthonormality error (as 7-Scenes stores them); frames 2 has no pose file and frame 4
    a lost (non-finite) pose. ``broken``: that frame's pose is a reflection. Returns the
    frame indices that have a pose."""
    rng = np.random.default_rng(1)
    seq = folder / "seq-01"
    seq.mkdir(parents=True)
    with_pose = []
    for i in range(6):
        pose = np.eye(4)
        pose[:3, :3] = LOOK_X
        pose[:3, 3] = [0.1 * i, 0.05 * i, 0.4]
        depth = render_depth(_room(), CAM, pose)
        write_depth_png(seq / f"frame-{i:06d}.depth.png", depth, 1000.0)
        stored = pose.copy()
        stored[:3, :3] = _near_rigid(rng, 1e-4)
        if i == broken:
            stored[:3, 0] *= -1.0
        if i == 4:
            stored[0, 0] = np.nan
        if i != 2:
            np.savetxt(seq / f"frame-{i:06d}.pose.txt", stored, fmt="%.6f")
        if i not in (2, 4):
            with_pose.append(i)
    np.savetxt(folder / "camera-intrinsics.txt", CAM.matrix)
    return with_pose


def test_near_rigid_7scenes_poses_read_repaired_and_counted(tmp_path):
    with_pose = write_near_rigid_7scenes(tmp_path / "7s")
    source = open_sequence(tmp_path / "7s")
    details = source.details()
    assert details["poses_checked"] == details["poses_reorthonormalised"] == len(with_pose)
    assert details["pose_tolerance"] == POSE_TOLERANCE
    frames = list(iter_sequence(tmp_path / "7s"))
    assert [f.index for f in frames if f.T_world_cam is not None] == with_pose
    for f in frames:
        if f.T_world_cam is not None:
            r = f.T_world_cam[:3, :3]
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)


def test_a_non_rigid_pose_stops_both_commands_naming_file_and_frame(tmp_path, capsys):
    write_near_rigid_7scenes(tmp_path / "7s", broken=3)
    bad = tmp_path / "7s" / "seq-01" / "frame-000003.pose.txt"
    for argv in (
        ["sequence", str(tmp_path / "7s"), "--out", str(tmp_path / "seq"), "-q"],
        ["accuracy", str(tmp_path / "7s"), "--out", str(tmp_path / "acc"), "-q"],
    ):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2
        assert f"vcnav: error: {bad}: frame 3: rotation block is a reflection" in err
        assert "Traceback" not in err


@pytest.mark.slow
def test_sequence_and_accuracy_accept_near_rigid_poses_and_agree_on_frames(
    tmp_path, capsys, caplog
):
    with_pose = write_near_rigid_7scenes(tmp_path / "7s")
    code, _, err = run_cli(
        capsys, "sequence", str(tmp_path / "7s"), "--out", str(tmp_path / "seq"), "-q",
        "--no-plots", "--cone-height", "1.5",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads((tmp_path / "seq" / "summary.json").read_text())
    assert summary["source"]["poses_reorthonormalised"] == len(with_pose)
    rows = _rows(tmp_path / "seq" / "frames.csv")
    posed = [int(r["index"]) for r in rows if r["cam_x"]]
    assert posed == with_pose
    code, _, err = run_cli(
        capsys, "accuracy", str(tmp_path / "7s"), "--out", str(tmp_path / "acc"), "-q",
        "--voxel", "0.05", "--cone-height", "1.5", "--sensor", "kinect_v1",
    )  # fmt: skip
    assert code == 0, err
    # a sensor model on a real recording: said, and the raw frames scored beside it
    assert any("adds its noise" in m and "kinect_v1" in m for m in caplog.messages)
    rows = _rows(tmp_path / "acc" / "accuracy.csv")
    assert {r["sensor"] for r in rows} == {"none", "kinect_v1"}
    settings = json.loads((tmp_path / "acc" / "accuracy.json").read_text())
    assert settings["sequence"]["poses_reorthonormalised"] == len(with_pose)
    scored = sorted({int(r["frame"]) for r in rows})
    assert scored == with_pose


# --------------------------------------------------------------------------- defaults
@pytest.mark.slow
def test_most_frames_fallback_names_cone_height_and_the_measured_depths(tmp_path, capsys, caplog):
    from vcnav_perception.sequences.scene_depth import cone_height_note

    depth = {"frames": 4, "median_m": 1.9, "p10_m": 1.2, "p90_m": 2.9}
    assert cone_height_note({"fallback": 1, "avoidance": 3, "invalid": 9}, 3.5, depth) is None
    note = cone_height_note({"fallback": 3, "avoidance": 1, "invalid": 9}, 3.5, depth)
    assert note is not None and note.startswith("3 of 4 frames are fallback")
    assert "--cone-height" in note and "median 1.9 m" in note and "1.2-2.9 m" in note

    write_near_rigid_7scenes(tmp_path / "7s")
    code, _, err = run_cli(
        capsys, "sequence", str(tmp_path / "7s"), "--out", str(tmp_path / "seq"), "-q",
        "--no-plots",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads((tmp_path / "seq" / "summary.json").read_text())
    assert summary["modes"]["fallback"] == 6  # a wall 3 m ahead inside the 3.5 m cones
    # the frames' depths, measured independently of the sample: every pixel of every frame
    pooled = np.concatenate([f.depth[np.isfinite(f.depth)] for f in iter_sequence(tmp_path / "7s")])
    scene = summary["scene_depth"]
    assert scene["frames"] == 6
    assert abs(scene["median_m"] - np.median(pooled)) < 0.1
    assert scene["p10_m"] < scene["median_m"] < scene["p90_m"]
    # the fixture's frames 2 and 4 have no pose: that is said beside the cone-height note
    warning, no_pose = summary["warnings"]
    assert no_pose.startswith("2 of 6 frames have no pose") and "--poses" in no_pose
    assert "--cone-height" in warning and f"median {scene['median_m']:g} m" in warning
    assert warning in caplog.messages  # the CLI logs to stderr as "vcnav: ..."
    caplog.clear()
    code, _, err = run_cli(
        capsys, "sequence", str(tmp_path / "7s"), "--out", str(tmp_path / "short"), "-q",
        "--no-plots", "--cone-height", "1.0",
    )  # fmt: skip
    summary = json.loads((tmp_path / "short" / "summary.json").read_text())
    assert summary["modes"]["fallback"] < 3
    assert [w for w in summary["warnings"] if "--cone-height" in w] == []
    assert any(w.startswith("2 of 6 frames have no pose") for w in summary["warnings"])
    assert not any("--cone-height" in m for m in caplog.messages)


def test_accuracy_report_explains_an_empty_false_free_rate():
    from vcnav_perception.evaluation.accuracy import empty_rate_note

    row = {"sensor": "kinect_v1", "filter": "median", "reported_free": 0}
    settings = {"cones": {"height_m": 3.5}, "scene_depth": {"median_m": 2.0, "p10_m": 1.1,
                                                            "p90_m": 3.4, "frames": 5}}  # fmt: skip
    note = empty_rate_note([row, {**row, "filter": "none", "reported_free": 12}], settings)
    assert note.startswith("**No false-free rate (`-`) for kinect_v1/median**")
    assert "3.5 m high (`--cone-height`)" in note and "median 2 m (10-90 %: 1.1-3.4 m)" in note
    assert empty_rate_note([{**row, "reported_free": 1}], settings) == ""


# --------------------------------------------------------------------------- too near
def _near_and_far_scene():
    """A sphere 0.5 m off the axis at 0.6 m depth (nearer than a 0.8 m minimum range) in
    front of a wall 3 m away, its true depth and as a sensor with a 0.8 m minimum range
    gives it (NaN where nearer)."""
    from helpers import ray_sphere_depth

    from vcnav_perception.camera.sensors import RangeLimits

    cam = PinholeCamera(160, 120, 120.0, 120.0, 79.5, 59.5)
    truth = np.minimum(ray_sphere_depth(cam, (0.15, 0.0, 0.65), 0.12), 3.0).astype(np.float32)
    sensed, _ = RangeLimits(0.8, 10.0).apply(truth.copy(), cam, None)
    assert np.isnan(sensed).any() and not np.isnan(truth).any()
    return cam, truth, sensed


def test_near_reads_holes_of_a_too_near_surface_so_nothing_it_blocks_is_free():
    """``unknown='near'`` blocks at least what ``blocked`` does and what the true surface
    (that the minimum range hid) blocks; isolated invalid pixels are not holes."""
    from vcnav_perception.perception.depth import scan_depth
    from vcnav_perception.vision.cones import VisionCones

    cam, truth, sensed = _near_and_far_scene()
    cones = VisionCones(half_angles_deg=(5, 10, 15, 20), height=1.5, boundaries=72)

    def blocked(depth, **kw):
        return ~scan_depth(depth, cam, cones, clearance=0.25, **kw).free

    true = blocked(truth)
    plain = blocked(sensed, unknown="blocked")
    near = blocked(sensed, unknown="near", near_range=0.8)
    hidden = true & ~plain  # blocked in truth, reported free: the minimum range hid them
    assert hidden.sum() >= 10
    assert np.all(plain <= near) and np.all(true <= near)
    # a frame without holes: 'near' is 'blocked'
    np.testing.assert_array_equal(blocked(truth, unknown="near", near_range=0.8), true)
    # no minimum range known, or one inside the clearance: 'near' is 'blocked'
    np.testing.assert_array_equal(blocked(sensed, unknown="near"), plain)
    np.testing.assert_array_equal(blocked(sensed, unknown="near", near_range=0.2), plain)
    # isolated dropouts (every 7th pixel of the far wall) are not holes
    wall = np.full(cam.shape, 3.0, dtype=np.float32)
    wall.flat[::7] = np.nan
    np.testing.assert_array_equal(
        blocked(wall, unknown="near", near_range=0.8), blocked(wall, unknown="blocked")
    )


def test_near_policy_refuses_scan_only_frames():
    from vcnav_perception.perception.depth import DepthPerception
    from vcnav_perception.vision.cones import VisionCones
    from vcnav_perception.world.obstacles import ObstacleSet

    # a camera measuring from 0.5 m: holes may hide surfaces beyond the 0.25 m clearance
    perception = DepthPerception(
        ObstacleSet([]), VisionCones(), 0.25, CAM, unknown="near", render="full", min_range=0.5
    )
    assert not perception.scan_only_possible
    with pytest.raises(InputError, match=r"^render: scan-only frames .* unknown: near"):
        perception.render = "scan"
    # measuring from 5 cm: whatever is nearer is inside the clearance, scan-only is fine
    clean = DepthPerception(ObstacleSet([]), VisionCones(), 0.25, CAM, unknown="near")
    assert clean.scan_only_possible


# --------------------------------------------------------------------------- readers
def _redwood(folder: Path, logs: dict[str, list[np.ndarray]]) -> Path:
    (folder / "depth").mkdir(parents=True)
    for i in range(3):
        write_depth_png(folder / "depth" / f"{i:06d}.png", np.full(CAM.shape, 2.0), 1000.0)
    for name, poses in logs.items():
        lines = []
        for i, pose in enumerate(poses):
            lines += [f"{i} {i} {i + 1}", *(" ".join(f"{v:.9f}" for v in row) for row in pose)]
        (folder / name).write_text("\n".join(lines) + "\n")
    np.savetxt(folder / "camera-intrinsics.txt", CAM.matrix)
    return folder


def _at(x: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = LOOK_X
    pose[:3, 3] = [x, 0.0, 1.0]
    return pose


def test_redwood_reads_trajectory_log_before_odometry_log(tmp_path, caplog):
    trajectory = [_at(0.1 * i) for i in range(3)]
    odometry = [_at(2.0 + i) for i in range(3)]  # Open3D's fixture starts near (2, 2, -0.3)
    both = _redwood(tmp_path / "both", {"odometry.log": odometry, "trajectory.log": trajectory})
    source = open_sequence(both, intrinsics=INTRINSICS)
    assert source.details()["poses"] == "trajectory.log"
    assert "not odometry.log" in source.details()["pose_choice"]
    assert "trajectory.log" in source.describe()
    xs = [f.T_world_cam[0, 3] for f in iter_sequence(both, intrinsics=INTRINSICS)]
    np.testing.assert_allclose(xs, [0.0, 0.1, 0.2])
    assert not caplog.messages
    only = _redwood(tmp_path / "only", {"odometry.log": odometry})
    source = open_sequence(only, intrinsics=INTRINSICS)
    assert source.details()["poses"] == "odometry.log"
    [warning] = caplog.messages
    assert "odometry.log is the only .log" in warning and "--poses" in warning


def test_mixed_colour_and_depth_folder_takes_the_depth_images(tmp_path, capsys):
    import cv2

    named = tmp_path / "named"  # as tum_single_frames: x.png (colour) beside x_depth.png
    named.mkdir()
    for stem in ("a", "b"):
        cv2.imwrite(str(named / f"{stem}.png"), np.zeros((*CAM.shape, 3), np.uint8))
        write_depth_png(named / f"{stem}_depth.png", np.full(CAM.shape, 2.0), 5000.0)
    source = open_sequence(named, intrinsics=INTRINSICS, depth_scale=5000)
    assert [Path(e.source).name for e in source.entries()] == ["a_depth.png", "b_depth.png"]
    assert "2 other images left out" in source.describe()
    unnamed = tmp_path / "unnamed"  # no names to go by: the headers tell
    unnamed.mkdir()
    for i in range(3):
        cv2.imwrite(str(unnamed / f"{2 * i}.png"), np.zeros((*CAM.shape, 3), np.uint8))
        write_depth_png(unnamed / f"{2 * i + 1}.png", np.full(CAM.shape, 2.0), 1000.0)
    source = open_sequence(unnamed, intrinsics=INTRINSICS, depth_scale=1000)
    assert [Path(e.source).name for e in source.entries()] == ["1.png", "3.png", "5.png"]
    assert source.details()["depth_images"].startswith("one-channel 16-bit by header")
    # no depth scale: the error names the flag, not a colour PNG
    code, _, err = run_cli(capsys, "sequence", str(named), "--intrinsics", INTRINSICS,
                           "--out", str(tmp_path / "out"), "-q")  # fmt: skip
    assert code == 2
    assert f"vcnav: error: {named}: --depth-scale: missing: a_depth.png is 16-bit depth" in err
    assert "colour (RGB) PNG" not in err and "channel" not in err


@needs_shared
def test_tum_single_frames_as_a_new_user_runs_them(tmp_path, capsys):
    """The README of ../shared: TUM frames with colour beside them, 16-bit, scale 5000."""
    assert SHARED is not None
    folder = SHARED / "tum_single_frames"
    argv = ["sequence", str(folder), "--intrinsics", "535.4,539.2,320.1,247.6", "-q"]
    code, _, err = run_cli(capsys, *argv, "--out", str(tmp_path / "a"))
    assert code == 2 and "--depth-scale: missing" in err
    code, out, err = run_cli(capsys, *argv, "--depth-scale", "5000", "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert "3 depth images (named as depth; 3 other images left out)" in out
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["frames"] == 3 and summary["modes"]["invalid"] == 0
    assert 0.5 < summary["scene_depth"]["median_m"] < 5.0


@pytest.mark.parametrize(
    ("write", "dataset", "formats"),
    [
        ("write_7scenes", "7-Scenes", "one 'tx ty tz qx qy qz qw' line per frame"),
        ("write_redwood", "Redwood", "a .log or one 'tx ty tz qx qy qz qw' line per frame"),
    ],
)
def test_untimed_datasets_refuse_a_timed_pose_file_naming_it(
    tmp_path: Path, write: str, dataset: str, formats: str
) -> None:
    import sequence_files

    folder = getattr(sequence_files, write)(tmp_path / "seq")
    timed = tmp_path / "groundtruth.txt"
    timed.write_text("0.0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n")
    with pytest.raises(InputError) as err:
        open_sequence(folder, poses=timed)
    message = str(err.value)
    assert message.startswith(str(timed)) and f"{dataset} frames have no timestamps" in message
    assert message.endswith(f"the pose file must be {formats}")
    # one line per frame is read by position
    listed = tmp_path / "pose.txt"
    listed.write_text("0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n")
    source = open_sequence(folder, poses=listed)
    assert source.repairs.checked == 2


def test_a_principal_point_outside_the_image_is_warned_naming_intrinsics(tmp_path, capsys, caplog):
    from sequence_files import CAM, write_dir

    from vcnav_perception.camera.pinhole import principal_point_note

    assert principal_point_note(CAM) is None
    folder = write_dir(tmp_path / "d")
    swapped = f"{CAM.fx},{CAM.fy},{10 * CAM.width},{CAM.cy}"  # cx far right of the image
    code, _, err = run_cli(
        capsys, "sequence", str(folder), "--intrinsics", swapped, "--out",
        str(tmp_path / "seq"), "-q", "--no-plots",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads((tmp_path / "seq" / "summary.json").read_text())
    (note,) = [w for w in summary["warnings"] if "principal point" in w]
    assert f"({10 * CAM.width:g}, {CAM.cy:g}) lies outside the {CAM.width}x{CAM.height}" in note
    assert "--intrinsics" in note and note in caplog.messages
