"""Recorded depth sequences: every format written by our own writers (bags by rosbags'),
read back to the same frames; per-frame processing; the shipped sequence replays its
flight; interrupted-then-resumed runs; bad input; the real third-party frames."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers import shared_depth
from sequence_files import (
    CAM,
    known_frames,
    write_7scenes,
    write_bag,
    write_dir,
    write_redwood,
    write_tum,
)

from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.resources import builtin_dir
from vcnav_perception.camera.depth_io import write_depth_png
from vcnav_perception.camera.pinhole import PinholeCamera
from vcnav_perception.perception.depth import scan_depth
from vcnav_perception.sequences import detect_format, iter_sequence, open_sequence
from vcnav_perception.sequences import run as run_module
from vcnav_perception.sequences.base import PoseTrack, load_intrinsics, read_pose_file
from vcnav_perception.sequences.process import FrameProcessor, SequenceConfig
from vcnav_perception.sequences.recording import TumRecorder
from vcnav_perception.sequences.run import run_sequence
from vcnav_perception.vision.cones import VisionCones
from vcnav_perception.world.geometry import quaternion_slerp

CONES = VisionCones(half_angles_deg=(5, 10, 15, 20), height=3.5, boundaries=60)
INTRINSICS = "60,60,39.5,29.5"


EXPECTED_MODES = ["destination", "avoidance", "fallback", "avoidance"]


FORMATS = {
    "tum": (lambda d: write_tum(d / "tum"), {}),
    "7scenes": (lambda d: write_7scenes(d / "7s"), {"zero": "far"}),
    "redwood": (lambda d: write_redwood(d / "rw"), {"zero": "far"}),
    "dir": (lambda d: write_dir(d / "npy"), {"intrinsics": INTRINSICS}),
    "rosbag-ros1-16UC1": (lambda d: write_bag(d / "a.bag", ros1=True), {"zero": "far"}),
    "rosbag-ros2-16UC1": (lambda d: write_bag(d / "b2", ros1=False), {"zero": "far"}),
    "rosbag-ros2-32FC1": (lambda d: write_bag(d / "c2", ros1=False, kind="32FC1"), {}),
    "rosbag-ros2-mcap-16UC1": (
        lambda d: write_bag(d / "m2", ros1=False, mcap=True),
        {"zero": "far"},
    ),
    "rosbag-ros2-mcap-32FC1": (
        lambda d: write_bag(d / "n2", ros1=False, kind="32FC1", mcap=True),
        {},
    ),
    "rosbag-ros1-compressed16": (
        lambda d: write_bag(d / "d.bag", ros1=True, kind="compressed16"),
        {"zero": "far"},
    ),
    "rosbag-ros2-compressed32": (
        lambda d: write_bag(d / "e2", ros1=False, kind="compressed32"),
        {"zero": "far"},
    ),
}


def test_mcap_bag_is_mcap_and_detected(tmp_path):
    path = write_bag(tmp_path / "m2", ros1=False, mcap=True)
    assert [p.suffix for p in path.iterdir() if p.name != "metadata.yaml"] == [".mcap"]
    assert "storage_identifier: mcap" in (path / "metadata.yaml").read_text()
    assert detect_format(path) == "rosbag"
    source = open_sequence(path, zero="far")
    assert source.count == len(known_frames()) and source.details()["bag"].startswith("ROS 2")


# --------------------------------------------------------------------------- every format
@pytest.mark.parametrize("name", list(FORMATS))
def test_every_format_reads_back_the_frames_it_was_written_with(tmp_path, name):
    make, options = FORMATS[name]
    path = make(tmp_path)
    assert detect_format(path) == name.split("-")[0]
    frames = list(iter_sequence(path, **options))
    originals = known_frames()
    assert [f.index for f in frames] == list(range(len(originals)))
    for frame, (depth, pose, t) in zip(frames, originals, strict=True):
        assert frame.error is None, frame.error
        assert frame.camera.shape == CAM.shape
        np.testing.assert_allclose(frame.camera.matrix, CAM.matrix)
        assert frame.depth is not None and frame.depth.dtype == np.float32
        np.testing.assert_array_equal(np.isposinf(frame.depth), np.isposinf(depth))
        assert not np.isnan(frame.depth).any()
        hit = np.isfinite(depth)
        # 16-bit millimetres round to 0.5 mm, TUM's scale to 0.1 mm, the inverse-depth
        # quantisation of compressed 32FC1 to ~ z^2 / A
        tol = 2e-3 if "compressed32" in name else 5.1e-4
        np.testing.assert_allclose(frame.depth[hit], depth[hit], atol=tol)
        if name.startswith("rosbag"):
            assert frame.timestamp == pytest.approx(t + 100, abs=1e-6)
            assert frame.T_world_cam is None  # bags give poses only through --poses
        else:
            np.testing.assert_allclose(frame.T_world_cam, pose, atol=1e-6)
            if name == "tum":
                assert frame.timestamp == pytest.approx(t)


@pytest.mark.parametrize("name", list(FORMATS))
def test_every_format_gives_the_decisions_known_by_construction(tmp_path, name):
    make, options = FORMATS[name]
    path = make(tmp_path)
    config = SequenceConfig(cones=CONES, clearance=0.25)
    run = run_sequence(path, tmp_path / "out", read=_read(options), config=config, plots=False)
    rows = _rows(tmp_path / "out" / "frames.csv")
    assert [r["mode"] for r in rows] == EXPECTED_MODES
    assert run.summary["modes"] == {"avoidance": 2, "destination": 1, "fallback": 1, "invalid": 0}
    scans = np.load(tmp_path / "out" / "scans.npz")
    assert scans["free"].shape == scans["range"].shape == (4, *CONES.shape)
    assert scans["range"].dtype == np.float32 and scans["free"].dtype == bool
    np.testing.assert_array_equal(scans["frame_index"], np.arange(4))
    # the stored scans are scan_depth's, frame by frame (a second, direct computation)
    for i, (depth, _, _) in enumerate(known_frames()):
        direct = scan_depth(depth, CAM, CONES, clearance=0.25)
        np.testing.assert_array_equal(scans["free"][i], direct.free)
        assert float(rows[i]["free_fraction_0"]) == pytest.approx(direct.free[0].mean(), abs=1e-6)


def _read(options: dict):
    from vcnav_perception.sequences.base import ReadOptions

    return ReadOptions(**options)


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_zero_depth_policy(tmp_path):
    """A raw 0 of a real sensor is unknown (so counts as blocked); --zero far reads it as no
    return; the recorder's camera.yaml says far and the reader honours it."""
    path = write_7scenes(tmp_path / "7s")
    first = next(iter_sequence(path))  # default: unknown
    assert first.error == "every pixel is 0 (no depth at all)"
    pole = list(iter_sequence(path))[1]
    assert np.isnan(pole.depth).sum() == (~np.isfinite(known_frames()[1][0])).sum()
    far = list(iter_sequence(path, zero="far"))
    assert np.isposinf(far[0].depth).all()
    tum = write_tum(tmp_path / "tum")
    assert "zero = far (camera.yaml)" in open_sequence(tum).describe()
    assert np.isnan(next(iter_sequence(tum, zero="unknown", start=1)).depth).any()


def test_recorder_keeps_invalid_pixels_apart_from_no_return(tmp_path):
    depth = np.full(CAM.shape, np.inf, dtype=np.float32)
    depth[10:20, 10:20] = np.nan  # invalid (nearer than min_range)
    depth[30:40, 30:40] = 2.0
    pose = np.eye(4)
    with TumRecorder(tmp_path, CAM, min_range=0.05) as rec:
        rec.write_frame(0.0, depth, pose)
    back = next(iter_sequence(tmp_path)).depth
    np.testing.assert_array_equal(np.isnan(back), np.isnan(depth))
    np.testing.assert_array_equal(np.isposinf(back), np.isposinf(depth))
    np.testing.assert_allclose(back[30:40, 30:40], 2.0)


# --------------------------------------------------------------------------- the shipped flight
def test_shipped_sequence_replays_the_recorded_flight(tmp_path):
    seq = builtin_dir("data") / "sequences" / "fig08_single_depth"
    config_run = run_sequence(
        seq, tmp_path / "replay", config=_scenario_config("fig08_single"), plots=False
    )
    rows = _rows(tmp_path / "replay" / "frames.csv")
    flight = {round(float(r["t"]), 6): r for r in _rows(seq / "flight" / "trajectory.csv")}
    assert len(rows) == 61 and config_run.summary["modes"]["invalid"] == 0
    same_mode = [r["mode"] == flight[round(float(r["timestamp"]), 6)]["mode"] for r in rows]
    same_cone = [r["cone"] == flight[round(float(r["timestamp"]), 6)]["cone"] for r in rows]
    assert np.mean(same_mode) >= 0.95
    assert np.mean(same_cone) >= 0.95
    # the flight met its obstacle: the replay must see it too, not only open sky
    assert sum(r["mode"] == "avoidance" for r in rows) >= 1


def _scenario_config(name: str) -> SequenceConfig:
    from vcnav_perception.sequences.job import sequence_job

    return sequence_job({"path": ".", "scenario": name}).config


# --------------------------------------------------------------------------- robustness
def test_unreadable_frames_are_invalid_and_processing_goes_on(tmp_path):
    folder = tmp_path / "bad"
    folder.mkdir()
    good = np.full(CAM.shape, 3.0, dtype=np.float32)
    write_depth_png(folder / "00.png", good, 1000.0)
    (folder / "01.png").write_bytes((folder / "00.png").read_bytes()[:60])  # truncated
    (folder / "02.png").write_bytes(b"")  # empty
    write_depth_png(folder / "03.png", np.full((30, 40), 3.0, dtype=np.float32), 1000.0)
    cv2.imwrite(str(folder / "04.png"), np.full(CAM.shape, 100, dtype=np.uint8))  # 8-bit
    write_depth_png(folder / "05.png", np.full(CAM.shape, np.inf, dtype=np.float32), 1000.0)
    cv2.imwrite(str(folder / "06.png"), np.zeros((*CAM.shape, 3), dtype=np.uint8))  # colour
    write_depth_png(folder / "07.png", good, 1000.0)
    (folder / "camera.yaml").write_text(
        f"width: {CAM.width}\nheight: {CAM.height}\nfx: 60\nfy: 60\ncx: 39.5\ncy: 29.5\n"
        "depth_scale: 1000\n"
    )
    run_sequence(folder, tmp_path / "out", config=SequenceConfig(cones=CONES), plots=False)
    rows = _rows(tmp_path / "out" / "frames.csv")
    modes = [r["mode"] for r in rows]
    assert modes[0] == modes[7] != "invalid"
    reasons = {int(r["index"]): r["reason"] for r in rows if r["mode"] == "invalid"}
    assert sorted(reasons) == [1, 2, 3, 4, 5, 6]
    assert "truncated" in reasons[1] and reasons[2] == "empty file"
    assert "40x30" in reasons[3] and "80x60" in reasons[3]
    assert "8-bit" in reasons[4] and "every pixel is 0" in reasons[5]
    assert "one channel" in reasons[6] and "colour" in reasons[6]


def test_a_sequence_none_of_whose_first_frames_decodes_names_the_file(tmp_path, capsys):
    """One colour image given as the sequence is an error naming that file; a folder of
    them names the folder, the first file and its reason, with a colon between."""
    from vcnav_perception.cli.commands import main

    colour = np.zeros((*CAM.shape, 3), dtype=np.uint8)
    (tmp_path / "rgb").mkdir()
    for i in range(2):
        cv2.imwrite(str(tmp_path / "rgb" / f"{i}.png"), colour)
    argv = ["sequence", "--intrinsics", INTRINSICS, "--depth-scale", "1000", "-q"]
    one = tmp_path / "rgb" / "0.png"
    code = main([*argv, str(one), "--out", str(tmp_path / "o1")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"error: {one}: cannot be read: depth image must have one channel" in err
    code = main([*argv, str(tmp_path / "rgb"), "--format", "dir", "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"{tmp_path / 'rgb'}: none of the first 2 depth images could be read (0.png: " in err


def test_a_listed_frame_that_is_not_a_file_is_invalid_saying_so(tmp_path):
    """A frame a listing names that is a FIFO or a folder is not "not found"; a FIFO is
    never opened (reading it would wait for a writer for ever)."""
    import os

    folder = tmp_path / "tum"
    (folder / "depth").mkdir(parents=True)
    good = np.full(CAM.shape, 3.0, dtype=np.float32)
    write_depth_png(folder / "depth" / "0.png", good, 5000.0)
    os.mkfifo(folder / "depth" / "1.png")
    (folder / "depth" / "2.png").mkdir()
    (folder / "depth.txt").write_text("".join(f"{i}.0 depth/{i}.png\n" for i in range(4)))
    (folder / "camera.yaml").write_text(
        f"width: {CAM.width}\nheight: {CAM.height}\nfx: 60\nfy: 60\ncx: 39.5\ncy: 29.5\n"
    )
    run_sequence(folder, tmp_path / "out", config=SequenceConfig(cones=CONES), plots=False)
    reasons = {int(r["index"]): r["reason"] for r in _rows(tmp_path / "out" / "frames.csv")}
    assert reasons[0] == ""
    assert reasons[1] == reasons[2] == "depth image is not a regular file"
    assert reasons[3] == "depth image not found"


def test_bad_input_is_one_line_naming_file_and_line(tmp_path, capsys):
    from vcnav_perception.cli.commands import main

    folder = write_dir(tmp_path / "npy")
    code = main(["sequence", str(folder), "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no intrinsics" in err and str(folder) in err
    lines = (folder / "pose.txt").read_text().splitlines()
    lines[2] = "0.1 0.2 nonsense"
    (folder / "pose.txt").write_text("\n".join(lines) + "\n")
    code = main(["sequence", str(folder), "--intrinsics", INTRINSICS, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert f"{folder / 'pose.txt'}: line 3:" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    code = main(["sequence", str(empty), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot tell the sequence format" in err
    with pytest.raises(SystemExit) as stop:  # argparse's own usage error
        main(["sequence", str(folder), "--format", "kinect"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and err.count("\n") == 1


def test_bad_flags_name_the_flag(tmp_path, capsys):
    from vcnav_perception.cli.commands import main

    folder = write_dir(tmp_path / "npy")
    base = ["sequence", str(folder), "--intrinsics", INTRINSICS, "--out", str(tmp_path / "o")]
    for extra, flag in (
        (["--heading", "0,0,-1"], "--heading"),
        (["--half-angles", "20,10"], "--half-angles"),
        (["--clearance", "-1"], "--clearance"),
        (["--goal", "1,2"], "--goal"),
        (["--intrinsics", "1,2,3"], "--intrinsics"),
    ):
        code = main([*base, *extra])
        err = capsys.readouterr().err
        assert code == 2 and flag in err and err.count("\n") == 1, (extra, err)


def test_an_out_that_cannot_be_a_folder_names_the_flag(tmp_path, capsys):
    """``vcnav sequence`` names ``--out`` (not the pipeline key ``out``) with the path, as
    the other commands do."""
    from vcnav_perception.cli.commands import main

    folder = write_dir(tmp_path / "npy")
    (tmp_path / "a_file").write_text("mine\n")
    for out, message in (
        (tmp_path / "a_file", f"{tmp_path / 'a_file'}: --out: is not a folder"),
        (tmp_path / "a_file" / "sub", f"{tmp_path / 'a_file' / 'sub'}: --out: cannot create"),
    ):
        code = main(["sequence", str(folder), "--intrinsics", INTRINSICS, "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1, err
    assert (tmp_path / "a_file").read_text() == "mine\n"


def test_a_fresh_run_does_not_replace_another_commands_summary(tmp_path, capsys):
    """``--out`` a folder that ``vcnav simulate`` wrote (a ``summary.json``, no
    ``frames.csv``): refused naming the folder, also with ``--resume`` (nothing to resume),
    the summary left as it was; ``--overwrite`` replaces it."""
    from vcnav_perception.cli.commands import main

    folder = write_dir(tmp_path / "npy")
    out = tmp_path / "flight"
    out.mkdir()
    (out / "summary.json").write_text('{"outcome": "reached"}\n')
    argv = ["sequence", str(folder), "--intrinsics", INTRINSICS, "--no-plots", "-q"]
    for extra in ([], ["--resume"]):
        code = main([*argv, "--out", str(out), *extra])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert f"{out}: was made by vcnav simulate (it holds summary.json)" in err, err
        assert "--overwrite to replace it" in err
        assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
        assert (out / "summary.json").read_text() == '{"outcome": "reached"}\n'
    assert main([*argv, "--out", str(out), "--overwrite"]) == 0, capsys.readouterr().err
    assert "modes" in json.loads((out / "summary.json").read_text())


def test_pose_file_errors_name_the_line(tmp_path):
    path = tmp_path / "groundtruth.txt"
    path.write_text("# t tx ty tz qx qy qz qw\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 0\n")
    with pytest.raises(InputError, match=r"groundtruth.txt: line 3: quaternion norm is 0, not 1"):
        read_pose_file(path)
    path.write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match=r"line 2: must be 8 numbers"):
        read_pose_file(path)
    path.write_text("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match=r"line 2: timestamp goes backwards"):
        read_pose_file(path)
    path.write_text("0 0 0 0 0 0 0 1\n1 0 nan 0 0 0 0 1\n")  # as many numbers, one NaN
    with pytest.raises(InputError, match=r"line 2: value 3 is 'nan', not a finite number"):
        read_pose_file(path)
    path.write_text("0 0 0 0 0 0 1\n0 0 0 0 0 -inf 1\n")
    with pytest.raises(InputError, match=r"line 2: value 6 is '-inf', not a finite number"):
        read_pose_file(path)


# --------------------------------------------------------------------------- poses, intrinsics
def test_pose_association_interpolates_between_bracketing_poses(tmp_path):
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 90 deg about z
    track = PoseTrack(
        np.array([0.0, 0.01]), np.array([[0.0, 0, 0], [1.0, 2, 3]]), np.array([q0, q1]), "gt"
    )
    mid = track.at(0.0025, tolerance=0.02)
    np.testing.assert_allclose(mid[:3, 3], [0.25, 0.5, 0.75])
    angle = np.arctan2(mid[1, 0], mid[0, 0])
    assert angle == pytest.approx(np.pi / 8)  # a quarter of the way round: slerp
    np.testing.assert_allclose(quaternion_slerp(q0, q1, 0.5)[2], np.sin(np.pi / 8))
    assert track.at(0.5, tolerance=0.02) is None  # beyond the trajectory
    np.testing.assert_allclose(track.at(0.011, tolerance=0.002)[:3, 3], [1, 2, 3])  # nearest
    np.testing.assert_allclose(track.at(0.01, tolerance=0.0)[:3, 3], [1, 2, 3])  # exact


def test_intrinsics_from_K_open3d_and_yaml(tmp_path):
    from vcnav_perception._shared._open3d import open3d

    o3d = open3d()
    intrinsic = o3d.camera.PinholeCameraIntrinsic(640, 480, 500.0, 510.0, 320.5, 241.5)
    expected = PinholeCamera(640, 480, 500.0, 510.0, 320.5, 241.5)
    path = tmp_path / "intrinsic.json"
    o3d.io.write_pinhole_camera_intrinsic(str(path), intrinsic)
    for camera in (
        PinholeCamera.from_open3d(intrinsic),
        PinholeCamera.from_open3d(path),
        PinholeCamera.from_open3d(json.loads(path.read_text())),
        PinholeCamera.from_K(expected.matrix, 640, 480),
    ):
        assert camera == expected or camera.matrix.tolist() == expected.matrix.tolist()
        assert camera.shape == (480, 640)
    with TumRecorder(tmp_path / "rec", expected) as _:
        pass
    assert PinholeCamera.from_yaml(tmp_path / "rec" / "camera.yaml").matrix.tolist() == (
        expected.matrix.tolist()
    )
    with pytest.raises(InputError, match="skew"):
        PinholeCamera.from_K([[500, 1, 320], [0, 500, 240], [0, 0, 1]], 640, 480)
    k_file = tmp_path / "K.txt"
    np.savetxt(k_file, expected.matrix)
    assert load_intrinsics(k_file).fx == 500.0
    assert load_intrinsics("481.2,-480,319.5,239.5").fy == -480.0
    with pytest.raises(InputError, match="intrinsics: must be 4 numbers fx,fy,cx,cy"):
        load_intrinsics("1,2,3")


def test_negative_fy_is_the_flipped_positive_camera(tmp_path):
    """A sequence with ICL-NUIM's negative fy scans like the row-flipped image with the
    positive fy, frame by frame."""
    depth = known_frames()[1][0].copy()
    depth[:20, 10:25] = 1.5  # something not symmetric about the middle row
    for name, image, fy in (("neg", depth, -60.0), ("pos", depth[::-1], 60.0)):
        (tmp_path / name).mkdir()
        np.save(tmp_path / name / "0.npy", image)
        run_sequence(
            tmp_path / name,
            tmp_path / f"out-{name}",
            read=_read({"intrinsics": f"60,{fy},39.5,29.5"}),
            config=SequenceConfig(cones=CONES),
            plots=False,
        )
    a, b = np.load(tmp_path / "out-neg" / "scans.npz"), np.load(tmp_path / "out-pos" / "scans.npz")
    np.testing.assert_array_equal(a["free"], b["free"])
    assert a["free"].any() and not a["free"].all()


def test_motion_heading_follows_the_poses(tmp_path):
    """The camera moves 30 degrees off its optical axis: the cone axis is that direction."""
    folder = tmp_path / "moving"
    folder.mkdir()
    lines = []
    direction = np.array([np.sin(np.pi / 6), 0.0, np.cos(np.pi / 6)])  # camera frame
    for i in range(3):
        np.save(folder / f"{i}.npy", np.full(CAM.shape, np.inf, dtype=np.float32))
        lines.append(" ".join(map(str, [*(0.2 * i * direction), 0, 0, 0, 1])))
    (folder / "pose.txt").write_text("\n".join(lines) + "\n")
    config = SequenceConfig(cones=CONES, heading="motion")
    run_sequence(
        folder, tmp_path / "out", read=_read({"intrinsics": INTRINSICS}), config=config, plots=False
    )
    rows = _rows(tmp_path / "out" / "frames.csv")
    heading = np.array([[float(r[f"heading_cam_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(heading[0], [0, 0, 1])  # not moved yet: the optical axis
    np.testing.assert_allclose(heading[1:], [direction, direction], atol=1e-6)  # 6 digits
    processor = FrameProcessor(SequenceConfig(heading="motion"))
    pose = np.eye(4)
    processor.advance(pose)
    pose2 = np.eye(4)
    pose2[:3, 3] = [0, 0, -1.0]  # moving backwards
    processor.advance(pose2)
    frames = list(iter_sequence(folder, intrinsics=INTRINSICS))
    behind = processor.process(_with_pose(frames[0], pose2))
    assert behind.mode == "invalid" and "behind the camera" in behind.reason


def _with_pose(frame, pose):
    from dataclasses import replace

    return replace(frame, T_world_cam=pose)


# --------------------------------------------------------------------------- resume
def _compare_runs(a: Path, b: Path) -> None:
    assert (a / "frames.csv").read_bytes() == (b / "frames.csv").read_bytes()
    sa, sb = np.load(a / "scans.npz"), np.load(b / "scans.npz")
    assert sorted(sa.files) == sorted(sb.files) == ["frame_index", "free", "known", "range"]
    for key in sa.files:
        np.testing.assert_array_equal(sa[key], sb[key])
    ja, jb = (
        json.loads((a / "summary.json").read_text()),
        json.loads((b / "summary.json").read_text()),
    )
    for volatile in ("timing_ms", "frames_per_s", "resumed_from", "frames_processed"):
        ja.pop(volatile), jb.pop(volatile)
    assert ja == jb


def test_interrupted_then_resumed_run_equals_an_uninterrupted_one(tmp_path, monkeypatch):
    seq = write_tum(tmp_path / "tum")
    config = SequenceConfig(cones=CONES)
    run_sequence(seq, tmp_path / "whole", config=config, plots=False)

    # 1. stopped by --limit, then resumed
    run_sequence(seq, tmp_path / "limited", config=config, plots=False, limit=2)
    assert len(_rows(tmp_path / "limited" / "frames.csv")) == 2
    resumed = run_sequence(seq, tmp_path / "limited", config=config, plots=False, resume=True)
    assert resumed.summary["resumed_from"] == 2 and resumed.summary["frames_processed"] == 2
    _compare_runs(tmp_path / "whole", tmp_path / "limited")

    # 2. Ctrl-C in the middle of frame 2: what was finished is kept, scans.npz assembled
    calls = {"n": 0}
    original = FrameProcessor.process

    def interrupted(self, frame, heading=None):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, frame, heading)

    monkeypatch.setattr(FrameProcessor, "process", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sequence(seq, tmp_path / "ctrl-c", config=config, plots=False)
    monkeypatch.setattr(FrameProcessor, "process", original)
    summary = json.loads((tmp_path / "ctrl-c" / "summary.json").read_text())
    assert summary["complete"] is False and summary["frames"] == 2
    assert np.load(tmp_path / "ctrl-c" / "scans.npz")["free"].shape[0] == 2
    run_sequence(seq, tmp_path / "ctrl-c", config=config, plots=False, resume=True)
    _compare_runs(tmp_path / "whole", tmp_path / "ctrl-c")

    # 3. killed while writing: half a CSV row and a record too many
    out = tmp_path / "killed"
    run_sequence(seq, out, config=config, plots=False, limit=3)
    with open(out / "frames.csv", "ab") as fh:
        fh.write(b"3,1.500000,depth/1.5")
    with open(out / run_module.RECORDS, "ab") as fh:
        fh.write(b"\x00" * 100)
    run_sequence(seq, out, config=config, plots=False, resume=True)
    _compare_runs(tmp_path / "whole", out)
    rows = _rows(out / "frames.csv")
    assert [r["index"] for r in rows] == ["0", "1", "2", "3"]  # no row twice

    # a finished run resumed again changes nothing
    run_sequence(seq, out, config=config, plots=False, resume=True)
    _compare_runs(tmp_path / "whole", out)


def test_resume_refuses_other_options_and_overwriting_needs_asking(tmp_path):
    seq = write_tum(tmp_path / "tum")
    run_sequence(seq, tmp_path / "o", config=SequenceConfig(cones=CONES), plots=False, limit=2)
    with pytest.raises(InputError, match="clearance_m: differs from the run being resumed"):
        run_sequence(
            seq, tmp_path / "o", config=SequenceConfig(cones=CONES, clearance=0.0), resume=True
        )
    with pytest.raises(InputError, match="--resume continues it, --overwrite starts again"):
        run_sequence(seq, tmp_path / "o", config=SequenceConfig(cones=CONES))
    run_sequence(
        seq, tmp_path / "o", config=SequenceConfig(cones=CONES), overwrite=True, plots=False
    )
    assert len(_rows(tmp_path / "o" / "frames.csv")) == 4


# --------------------------------------------------------------------------- overlays, video
def test_overlays_video_and_plot_are_written_frame_by_frame(tmp_path):
    from PIL import Image

    seq = write_tum(tmp_path / "tum")
    run = run_sequence(
        seq,
        tmp_path / "o",
        config=SequenceConfig(cones=CONES),
        overlays=True,
        video=tmp_path / "o" / "run.gif",
        fps=4,
    )
    pngs = sorted((tmp_path / "o" / "overlays").glob("*.png"))
    assert [p.name for p in pngs] == [f"{i:06d}.png" for i in range(4)]
    image = cv2.imread(str(pngs[1]))
    assert image.shape == (CAM.height, CAM.width + 70, 3)  # the frame and its colour bar
    with Image.open(run.files["video"]) as gif:
        assert gif.n_frames == 4 and gif.info["duration"] == 250
    assert run.files["plot"].stat().st_size > 1000
    assert not list((tmp_path / "o").glob(".run.*.tmp*"))  # no temporary video left


def test_video_writer_streams_and_is_atomic(tmp_path):
    from PIL import Image

    from vcnav_perception.output.overlay import VideoWriter

    path = tmp_path / "v.gif"
    with VideoWriter(path, fps=10) as video:
        for i in range(5):
            frame = np.zeros((40, 60, 3), dtype=np.uint8)
            frame[:, 10 * i : 10 * i + 10] = (0, 0, 255)  # a red bar moving right
            video.append(frame)
            assert not path.exists()  # only a temporary file until close
    with Image.open(path) as gif:
        assert gif.n_frames == 5
        gif.seek(3)
        rgb = np.asarray(gif.convert("RGB"))
    assert tuple(rgb[20, 35]) == (255, 0, 0) and tuple(rgb[20, 5]) == (0, 0, 0)
    with pytest.raises(RuntimeError), VideoWriter(tmp_path / "broken.mp4", fps=10) as video:
        video.append(np.zeros((40, 60, 3), dtype=np.uint8))
        raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == [path]  # the aborted video left nothing behind


# --------------------------------------------------------------------------- the real frames
SHARED = shared_depth()
needs_shared = pytest.mark.skipif(SHARED is None, reason="../shared/data/depth is not here")


@needs_shared
@pytest.mark.parametrize(
    ("folder", "intrinsics", "scale", "valid"),
    [
        ("slambook2_ch5_rgbd", "518.0,519.0,325.5,253.5", "1000", (0.65, 0.75)),
        ("synthetic_iclnuim_livingroom_slambook2", "481.2,-480.0,319.5,239.5", "5000", (1.0, 1.0)),
    ],
)
def test_real_sequences_with_poses_through_vcnav_sequence(
    tmp_path, capsys, folder, intrinsics, scale, valid
):
    from vcnav_perception.cli.commands import main

    assert SHARED is not None
    path = SHARED / folder
    out = tmp_path / "out"
    code = main(
        [
            "sequence",
            str(path),
            "--intrinsics",
            intrinsics,
            "--depth-scale",
            scale,
            "--out",
            str(out),
            "-q",
            "--no-plots",
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert "detected dir: 5 depth images, poses from pose.txt" in capsys.readouterr().out
    rows = _rows(out / "frames.csv")
    assert [r["file"] for r in rows] == [
        f"depth/{i}.{'pgm' if 'ch5' in folder else 'png'}" for i in range(1, 6)
    ]
    fractions = np.array([float(r["valid_fraction"]) for r in rows])
    assert np.all((fractions >= valid[0]) & (fractions <= valid[1]))
    assert all(r["mode"] in ("avoidance", "fallback", "destination") for r in rows)
    # indoor rooms: walls within the 3.5 m cones, so every frame sees obstacles
    assert all(r["mode"] != "destination" for r in rows)
    poses = np.loadtxt(path / "pose.txt")
    cams = np.array([[float(r[f"cam_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(cams, poses[:, :3], atol=1e-6)
    world = np.array([[float(r[f"dir_world_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(np.linalg.norm(world, axis=1), 1.0, atol=1e-6)


@needs_shared
def test_real_tum_frames_and_icl_negative_fy_cross_check(tmp_path):
    assert SHARED is not None
    frames = list(
        iter_sequence(
            str(SHARED / "tum_single_frames" / "slambook2_ch7_*_depth.png"),
            intrinsics="520.9,521.0,325.1,249.7",
            depth_scale=5000,
        )
    )
    assert len(frames) == 2 and all(f.error is None for f in frames)
    assert all(0.6 < float(np.mean(~np.isnan(f.depth))) < 0.7 for f in frames)
    icl = SHARED / "synthetic_iclnuim_livingroom_slambook2"
    frame = next(iter_sequence(icl, intrinsics="481.2,-480.0,319.5,239.5", depth_scale=5000))
    upright = PinholeCamera(640, 480, 481.2, 480.0, 319.5, 239.5)
    processor = FrameProcessor(SequenceConfig())
    a = processor.process(frame)
    b = processor.process(_flipped(frame, upright))
    np.testing.assert_array_equal(a.scan.free, b.scan.free)
    assert a.mode == b.mode


def _flipped(frame, camera):
    from dataclasses import replace

    return replace(frame, depth=frame.depth[::-1].copy(), camera=camera)


def test_min_depth_cut_on_integers_equals_the_cut_in_metres():
    """Decoding cuts depths below min_depth on the raw integers (cheaper); the same cut in
    metres after depth_from_raw gives the same image, for every 16-bit value."""
    from vcnav_perception.camera.depth_io import depth_from_raw
    from vcnav_perception.sequences.base import Decoding

    raw = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    for zero in ("unknown", "far"):
        decoding = Decoding(scale=5000.0, zero=zero, min_depth=0.05, invalid_raw=65535)
        fast = decoding.depth(raw, "all values")
        slow = depth_from_raw(raw, 5000.0, zero=zero, invalid=65535)
        slow[slow < 0.05] = np.nan
        exact = raw == 250  # 250 / 5000 is 0.05 m exactly: not below it (float32 may say so)
        np.testing.assert_array_equal(fast[~exact], slow[~exact])
        assert np.isnan(fast.ravel()[1:250]).all() and not np.isnan(fast.ravel()[250])


# --------------------------------------------------------------------------- integers vs metres
#: 19 200 pixels: a near wall puts more than the 16 384 the direct test takes in reach, so
#: the tiled search runs too.
RAW_CAM = PinholeCamera(160, 120, 120.0, 120.0, 79.5, 59.5)
RAW_CONES = VisionCones(half_angles_deg=(5, 10, 15, 20), height=3.5, boundaries=48)


def _raw_frames(scale: float, invalid: int) -> list[np.ndarray]:
    """16-bit images (``scale`` raw units per metre) with every kind of pixel: no return
    (0), the format's invalid value, depths below and beyond the range limits of
    :func:`_limited`, surfaces in reach and out of it, points nearer than ``rho``, and a
    wall that fills most of the image; the rest 12 m away."""
    rng = np.random.default_rng(5)
    h, w = RAW_CAM.shape
    open_sky = np.full((h, w), 12.0)
    open_sky[:30, :40] = 0.0
    pole = open_sky.copy()
    pole[:, 70:95] = 2.5
    pole[90:, :40] = 9.0  # beyond max_range
    wall = np.full((h, w), 1.2)
    wall[:, :12] = 0.0
    rough = open_sky.copy()
    patch = rng.uniform(0.05, 8.0, (60, 60))
    patch[rng.random(patch.shape) < 0.1] = 0.0
    patch[20:24, 20:24] = 0.12  # nearer than rho and than min_range
    rough[60:, :60] = patch
    images = []
    for metres in (open_sky, pole, wall, rough):
        raw = np.rint(metres * scale).astype(np.uint16)
        sprinkled = rng.random((h, w)) < 0.05
        sprinkled[:, 40:] = False
        raw[sprinkled] = invalid
        images.append(raw)
    return images


def _png(path: Path, raw: np.ndarray) -> None:
    ok, data = cv2.imencode(".png", raw)
    assert ok
    path.write_bytes(data.tobytes())


def write_raw(folder: Path, fmt: str) -> tuple[Path, dict]:
    """The frames of :func:`_raw_frames` in ``fmt``'s layout, and its reading options."""
    folder.mkdir(parents=True)
    k = RAW_CAM.matrix
    if fmt == "tum":  # the recorder's conventions: scale 5000, 1 = invalid (below 0.05 m)
        (folder / "depth").mkdir()
        stamps = []
        for i, raw in enumerate(_raw_frames(5000.0, 1)):
            _png(folder / "depth" / f"{i}.png", raw)
            stamps.append(f"{0.1 * i:.6f} depth/{i}.png")
        (folder / "depth.txt").write_text("\n".join(stamps) + "\n")
        (folder / "camera.yaml").write_text(
            f"width: {RAW_CAM.width}\nheight: {RAW_CAM.height}\nfx: {k[0, 0]}\nfy: {k[1, 1]}\n"
            f"cx: {k[0, 2]}\ncy: {k[1, 2]}\ndepth_scale: 5000.0\nmin_depth_m: 0.05\nzero: far\n"
        )
        return folder, {}
    frames = _raw_frames(1000.0, 65535)
    if fmt == "7scenes":
        for i, raw in enumerate(frames):
            _png(folder / f"frame-{3 * i:06d}.depth.png", raw)
        np.savetxt(folder / "camera-intrinsics.txt", k)
        return folder, {}
    if fmt == "redwood":
        (folder / "depth").mkdir()
        log = []
        for i, raw in enumerate(frames):
            _png(folder / "depth" / f"{i:06d}.png", raw)
            log += [f"{i} {i} {i + 1}", *(" ".join(map(str, row)) for row in np.eye(4))]
        (folder / "trajectory.log").write_text("\n".join(log) + "\n")
        intrinsic = {"width": RAW_CAM.width, "height": RAW_CAM.height,
                     "intrinsic_matrix": k.T.ravel().tolist()}  # fmt: skip
        (folder / "camera_intrinsic.json").write_text(json.dumps(intrinsic))
        return folder, {}  # zero: unknown (65535 is 65.5 m here, beyond max_range)
    for i, raw in enumerate(frames):  # dir
        _png(folder / f"{i}.png", raw)
    return folder, {"intrinsics": INTRINSICS.replace("60,60,39.5,29.5", "120,120,79.5,59.5"),
                    "depth_scale": 1000.0}  # fmt: skip


def _limited(rho: float) -> SequenceConfig:
    # unknown: blocked, as unknown: near with a minimum range beyond rho reads the holes in
    # metres, not on the integers (tests/sequences/test_recordings.py tests it)
    return SequenceConfig(
        cones=RAW_CONES, clearance=rho, min_range=0.3, max_range=6.0, unknown="blocked"
    )


def _run_in_metres(monkeypatch, *args, **kwargs):
    """``run_sequence`` with every frame converted to metres as a whole, as before frames
    kept their integers (``Decoding``'s own conversion, not its table)."""
    from vcnav_perception.sequences.base import Decoding

    with monkeypatch.context() as patch:
        patch.setattr(
            Decoding, "decode", lambda self, raw, _: (self._check(raw), self._metres(raw))[1]
        )
        return run_sequence(*args, **kwargs)


def test_a_frame_of_integers_converts_its_depth_once_when_first_asked(monkeypatch):
    import pickle
    from dataclasses import FrozenInstanceError, replace

    from vcnav_perception.camera.depth_io import RawDepth
    from vcnav_perception.camera.frames import DepthFrame
    from vcnav_perception.sequences.base import Decoding

    calls = []
    metres = RawDepth.metres
    monkeypatch.setattr(RawDepth, "metres", lambda self: calls.append(1) or metres(self))
    raw = RawDepth(np.array([[0, 1000], [2500, 7]], np.uint16), Decoding(1000.0, "far").table)
    camera = PinholeCamera(2, 2, 2.0, 2.0, 0.5, 0.5)
    frame = DepthFrame.from_raw(raw, camera, timestamp=0.5, index=3)
    assert frame.valid and frame.raw is raw and not calls  # nothing converted yet
    depth = frame.depth
    np.testing.assert_array_equal(depth, np.float32([[np.inf, 1.0], [2.5, 0.007]]))
    assert frame.depth is depth and len(calls) == 1  # converted once, then kept
    moved = replace(frame, T_world_cam=np.eye(4))  # a plain frame of the same metres
    assert moved.raw is None and moved.depth is depth and moved.index == 3
    again = pickle.loads(pickle.dumps(DepthFrame.from_raw(raw, camera)))
    np.testing.assert_array_equal(again.depth, depth)
    with pytest.raises(FrozenInstanceError):
        frame.depth = None
    assert not DepthFrame(None, camera, error="unreadable").valid


@pytest.mark.parametrize("fmt", ["tum", "7scenes", "redwood", "dir"])
@pytest.mark.parametrize("rho", [0.0, 0.25])
@pytest.mark.parametrize("config", [SequenceConfig, _limited])
def test_integers_give_the_results_of_metres(tmp_path, monkeypatch, fmt, rho, config):
    """The 16-bit path (boundary pixels converted alone, valid pixels counted on the
    integers, the pixels in reach found on them) writes the same files as converting every
    frame to metres first, for every format that keeps 16-bit frames."""
    from vcnav_perception.camera.depth_io import RawDepth
    from vcnav_perception.perception import depth as depth_module

    path, options = write_raw(tmp_path / fmt, fmt)
    cfg = config(rho) if config is _limited else SequenceConfig(cones=RAW_CONES, clearance=rho)
    frames = list(iter_sequence(path, **options))
    assert all(isinstance(f.raw, RawDepth) for f in frames)
    for frame in frames:  # the frames' metres are the conversion of the whole image
        np.testing.assert_array_equal(frame.depth, frame.raw.metres())
    reach = RAW_CONES.lengths.max() + 0.25
    assert np.count_nonzero(frames[2].depth * RAW_CAM.pixel_ray_norms <= reach) > 16384
    thresholds = []
    original = depth_module._RawReach.of.__func__
    with monkeypatch.context() as patch:  # which way the pixels in reach were found

        def spy(cls, *args):
            thresholds.append(original(cls, *args))
            return thresholds[-1]

        patch.setattr(depth_module._RawReach, "of", classmethod(spy))
        run_sequence(path, tmp_path / "int", read=_read(options), config=cfg, plots=False)
    assert (rho > 0) == any(t is not None for t in thresholds)
    _run_in_metres(monkeypatch, path, tmp_path / "m", read=_read(options), config=cfg, plots=False)
    _compare_runs(tmp_path / "int", tmp_path / "m")
    scans = np.load(tmp_path / "int" / "scans.npz")
    assert len({scan.tobytes() for scan in scans["free"]}) >= 3  # the frames scan apart
    assert any(
        0.0 < float(r["valid_fraction"]) < 1.0 for r in _rows(tmp_path / "int" / "frames.csv")
    )


@pytest.mark.parametrize(("ros1", "kind"), [(True, "16UC1"), (False, "compressed16")])
@pytest.mark.parametrize("rho", [0.0, 0.25])
def test_bag_integers_give_the_results_of_metres(tmp_path, monkeypatch, ros1, kind, rho):
    from vcnav_perception.camera.depth_io import RawDepth

    path = write_bag(tmp_path / ("a.bag" if ros1 else "b2"), ros1=ros1, kind=kind)
    assert all(isinstance(f.raw, RawDepth) for f in iter_sequence(path, zero="far"))
    read, cfg = _read({"zero": "far"}), SequenceConfig(cones=CONES, clearance=rho)
    run_sequence(path, tmp_path / "int", read=read, config=cfg, plots=False)
    _run_in_metres(monkeypatch, path, tmp_path / "m", read=read, config=cfg, plots=False)
    _compare_runs(tmp_path / "int", tmp_path / "m")


@pytest.mark.parametrize("rho", [0.0, 0.25])
def test_shipped_sequence_integers_give_the_results_of_metres(tmp_path, monkeypatch, rho):
    from dataclasses import replace

    seq = builtin_dir("data") / "sequences" / "fig08_single_depth"
    cfg = replace(_scenario_config("fig08_single"), clearance=rho)
    run_sequence(seq, tmp_path / "int", config=cfg, plots=False)
    _run_in_metres(monkeypatch, seq, tmp_path / "m", config=cfg, plots=False)
    _compare_runs(tmp_path / "int", tmp_path / "m")


def test_read_ahead_keeps_order_raises_where_the_reader_failed_and_stops() -> None:
    """The background reader of ``vcnav sequence`` yields frames in order, skips the
    unwanted ones, raises the reader's error after the frames before it, and stops its
    thread when the consumer stops early."""
    from types import SimpleNamespace

    from vcnav_perception.sequences.run import READ_AHEAD, _ReadAhead

    def entries(fail_at: int | None):
        for i in range(3 * READ_AHEAD):
            if i == fail_at:
                raise InputError("broken message", file="bag.db3")
            yield SimpleNamespace(index=i, read=lambda i=i: f"frame {i}")

    got = list(_ReadAhead(entries(None), 7, lambda i: i % 2 == 0))
    assert [e.index for e, _, _ in got] == list(range(7))
    assert [f for _, f, _ in got] == [f"frame {i}" if i % 2 == 0 else None for i in range(7)]
    seen = []
    reader = _ReadAhead(entries(5), None, lambda i: True)
    with pytest.raises(InputError, match="broken message"):
        for entry, _, _ in reader:
            seen.append(entry.index)
    reader.close()
    assert seen == [0, 1, 2, 3, 4]
    early = _ReadAhead(entries(None), None, lambda i: True)
    next(iter(early))
    early.close()
    assert not early._thread.is_alive()


def test_the_formats_are_a_table_of_readers():
    """``--format`` lists the readers of :data:`READERS`, each with its detect and open, and
    detection asks every one of them (the catch-all folder of images last)."""
    from vcnav_perception.sequences.readers import DETECTION_ORDER, READERS, SEQUENCE_FORMATS

    assert SEQUENCE_FORMATS == tuple(READERS) == ("tum", "7scenes", "redwood", "dir", "rosbag")
    assert sorted(DETECTION_ORDER) == sorted(READERS) and DETECTION_ORDER[-1] == "dir"
    assert all(callable(r.detect) and callable(r.open) and r.layout for r in READERS.values())


def test_sequence_job_heading_error_names_the_words_and_the_numbers() -> None:
    from vcnav_perception.sequences.job import sequence_job
    from vcnav_perception.sequences.process import HEADINGS

    with pytest.raises(InputError) as err:
        sequence_job({"path": ".", "heading": "sideways"})
    assert err.value.field == "heading"
    words = " or ".join(repr(h) for h in HEADINGS)
    assert err.value.reason == f"must be {words} or 3 comma-separated numbers, got 'sideways'"
    assert sequence_job({"path": ".", "heading": "0,0,1"}).config.heading == (0.0, 0.0, 1.0)


def test_a_damaged_frame_is_decoded_once_and_reported_only_by_us(tmp_path, capfd, monkeypatch):
    """A folder of PNGs whose first frame is cut off and third damaged: each file is decoded
    once (the size peek's decode is the frame's), stderr (file descriptor 2: libpng's and
    OpenCV's own lines would land there) holds only vcnav's lines, and both frames are
    invalid with their reason."""
    from vcnav_perception.cli.commands import main
    from vcnav_perception.sequences import base

    folder = tmp_path / "pngs"
    folder.mkdir()
    rng = np.random.default_rng(1)
    for i in range(4):
        write_depth_png(folder / f"{i:06d}.png", rng.uniform(1, 3, (60, 80)).astype(np.float32),
                        scale=1000)  # fmt: skip
    first = (folder / "000000.png").read_bytes()
    (folder / "000000.png").write_bytes(first[: len(first) // 2])
    third = bytearray((folder / "000002.png").read_bytes())
    third[len(third) // 2] ^= 0xFF
    (folder / "000002.png").write_bytes(bytes(third))
    decoded: dict[str, int] = {}
    real = base.decode_image

    def counted(path, *args, **kwargs):
        decoded[Path(path).name] = decoded.get(Path(path).name, 0) + 1
        return real(path, *args, **kwargs)

    monkeypatch.setattr(base, "decode_image", counted)
    out = tmp_path / "o"
    capfd.readouterr()
    code = main(["sequence", str(folder), "--intrinsics", INTRINSICS, "--depth-scale", "1000",
                 "--no-plots", "--out", str(out)])  # fmt: skip
    err = capfd.readouterr().err
    assert code == 0, err
    assert decoded == {f"{i:06d}.png": 1 for i in range(4)}
    assert all(line.startswith("vcnav: ") for line in err.splitlines()), err
    reasons = json.loads((out / "summary.json").read_text())["invalid_reasons"]
    assert reasons == {
        "cannot decode: truncated PNG (its IDAT chunk runs past the end of the file)": 1,
        "cannot decode: damaged PNG (its IDAT chunk fails its CRC)": 1,
    }
