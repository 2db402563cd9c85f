"""The accuracy sweep (vcnav_perception/evaluation/accuracy.py): rows, resume without duplicates,
determinism, the report; the sensor inside the depth perception (the same scan as the sweep
measures, ``noise_std`` as a Gaussian axial model, ``camera.sensor`` in scenario files); the
closed loop; ``vcnav accuracy`` and the pipeline job."""

from __future__ import annotations

import csv
import json
import logging
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import run_cli, write_yaml

from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.resources import builtin_scenario
from vcnav_perception.camera.filters import parse_filter
from vcnav_perception.camera.sensors import AxialNoise, Resolution, parse_sensor
from vcnav_perception.evaluation.accuracy import (
    ACCURACY_COLUMNS,
    ClosedLoop,
    FrameSource,
    ScanSettings,
    Sweep,
    degraded_scenario,
    measure,
    run_closed_loop,
    run_sweep,
    summarise,
)
from vcnav_perception.evaluation.reference import exact_references
from vcnav_perception.perception.depth import DepthPerception
from vcnav_perception.scenario import load_scenario
from vcnav_perception.simulation import build_perception, simulate
from vcnav_perception.world.kinematics import VehicleState

pytestmark = pytest.mark.usefixtures("quiet_logs")

SCENARIO = load_scenario("fig08_single")
#: States approaching the fig08 ball (at x = 18 - 0.3 t): far, near, beside it.
STATES = [
    (float(t), VehicleState.create([x, y, 5.0], [1.0, 0.1 * y, 0.0], 1.0))
    for t, x, y in [(0, 2.0, 0.0), (20, 8.0, 0.1), (30, 6.5, -0.4), (34, 6.0, 0.6)]
]


def source(states=STATES) -> FrameSource:
    settings = ScanSettings(
        SCENARIO.cones,
        SCENARIO.clearance,
        min_range=SCENARIO.camera.min_range,
        max_range=SCENARIO.camera.max_range,
    )
    return FrameSource(
        SCENARIO.name, "exact", settings, lambda: (len(states), exact_references(SCENARIO, states))
    )


SWEEP = Sweep(
    sensors=("none", "d435+dropout:0.1", "resolution:160x120"),
    noise_scales=(1.0, 3.0),
    filters=("none", "median"),
    seed=4,
)


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def metrics(rows):
    """Every row's cells except the timing, keyed by (frame, sensor, noise, filter)."""
    return {
        (r["frame"], r["sensor"], r["noise_scale"], r["filter"]): {
            k: v for k, v in r.items() if k != "seconds"
        }
        for r in rows
    }


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("acc") / "full"
    run_sweep(source(), SWEEP, out)
    return out


def test_sweep_writes_one_row_per_frame_and_configuration(full_run):
    rows = rows_of(full_run / "accuracy.csv")
    # none and the resolution run once, the noisy sensor at both noise scales; x 2 filters
    assert len(rows) == len(STATES) * (1 + 2 + 1) * 2
    assert list(rows[0]) == list(ACCURACY_COLUMNS)
    assert len(metrics(rows)) == len(rows)  # no duplicates
    ideal = [r for r in rows if r["sensor"] == "none" and r["filter"] == "none"]
    assert all(float(r["agreement"]) > 0.98 for r in ideal)
    blocked = sum(int(r["tp"]) + int(r["fn"]) for r in ideal)
    assert 0 < blocked < sum(int(r["boundaries"]) for r in ideal)  # the ball is seen
    for r in rows:
        assert int(r["tp"]) + int(r["fp"]) + int(r["fn"]) + int(r["tn"]) == int(r["boundaries"])
    report = (full_run / "report.md").read_text()
    assert "## Pooled over frames" in report and "d435+dropout:0.1" in report
    assert (full_run / "accuracy_vs_noise.png").stat().st_size > 10_000


def test_noise_costs_precision_and_the_median_wins_it_back(full_run):
    summary = {
        (s["sensor"], s["noise_scale"], s["filter"]): s
        for s in summarise(rows_of(full_run / "accuracy.csv"))
    }
    raw = summary[("d435+dropout:0.1", 3.0, "none")]
    smoothed = summary[("d435+dropout:0.1", 3.0, "median")]
    assert raw["fp"] > 0 and smoothed["fp"] < raw["fp"]


def test_resume_after_an_interruption_gives_the_same_rows_without_duplicates(full_run, tmp_path):
    out = tmp_path / "cut"
    out.mkdir()
    for name in ("accuracy.json", "accuracy.csv"):
        (out / name).write_bytes((full_run / name).read_bytes())
    text = (out / "accuracy.csv").read_text().splitlines(keepends=True)
    cut = "".join(text[: len(text) // 2]) + text[len(text) // 2][:25]  # a row cut mid-write
    (out / "accuracy.csv").write_text(cut)
    run_sweep(source(), SWEEP, out, resume=True)
    assert metrics(rows_of(out / "accuracy.csv")) == metrics(rows_of(full_run / "accuracy.csv"))
    # a further preprocessing on resume: only its rows are added
    more = replace(SWEEP, filters=(*SWEEP.filters, "inpaint"))
    run_sweep(source(), more, out, resume=True)
    rows = rows_of(out / "accuracy.csv")
    assert len(rows) == len(STATES) * 4 * 3 and len(metrics(rows)) == len(rows)


def test_resume_refuses_other_settings(full_run, tmp_path):
    out = tmp_path / "other"
    out.mkdir()
    for name in ("accuracy.json", "accuracy.csv"):
        (out / name).write_bytes((full_run / name).read_bytes())
    with pytest.raises(
        InputError,
        match=r"accuracy.json: seed: differs from the run being resumed \(was 4, now 5\)",
    ):
        run_sweep(source(), replace(SWEEP, seed=5), out, resume=True)
    settings = json.loads((out / "accuracy.json").read_text())
    height = settings["cones"]["height_m"]
    settings["cones"]["height_m"] = height + 1.0  # as if run with another --cone-height
    (out / "accuracy.json").write_text(json.dumps(settings))
    with pytest.raises(  # the cone entry that differs, not a cut-off dump of both cones
        InputError,
        match=re.escape(
            f"accuracy.json: height_m: differs from the run being resumed (was {height + 1.0!r}, "
            f"now {height!r})"
        ),
    ):
        run_sweep(source(), SWEEP, out, resume=True)


def test_same_seed_same_rows_other_seed_other_noise(full_run, tmp_path):
    again = tmp_path / "again"
    run_sweep(source(), SWEEP, again, report=False)
    assert metrics(rows_of(again / "accuracy.csv")) == metrics(rows_of(full_run / "accuracy.csv"))
    ref = next(exact_references(SCENARIO, STATES[2:3]))
    model = parse_sensor("d435:3")
    a = model.apply(ref.depth, ref.frame.camera, 1)[0]
    b = model.apply(ref.depth, ref.frame.camera, 2)[0]
    assert not np.array_equal(a, b)


def test_sweep_names_bad_entries():
    with pytest.raises(InputError, match=r"sensors\[1\]: unknown sensor 'kinect'"):
        Sweep(sensors=("none", "kinect")).configurations()
    with pytest.raises(InputError, match=r"filters\[0\]: unknown preprocessing step"):
        Sweep(filters=("blur",)).configurations()
    with pytest.raises(InputError, match=r"noise_scales\[0\]: must be a number >= 0"):
        Sweep(noise_scales=(-1.0,)).configurations()


# ----------------------------------------------------------------------------- the sensor in
#                                                                              DepthPerception
@pytest.mark.parametrize("spec", ["kinect_v1+dropout:0.05", "d435:2+resolution:320x240"])
def test_depth_perception_with_a_sensor_scans_what_the_sweep_measures(spec):
    model, median = parse_sensor(spec), parse_filter("median")
    settings = ScanSettings(
        SCENARIO.cones,
        SCENARIO.clearance,
        min_range=SCENARIO.camera.min_range,
        max_range=SCENARIO.camera.max_range,
    )
    for t, state in STATES[1:]:
        perception = build_perception(degraded_scenario(SCENARIO, model, median, 3), "depth")
        world = perception.scan(state, t)
        (ref,) = exact_references(SCENARIO, [(t, state)])
        measured, _ = measure(ref, model, median, settings, np.random.default_rng(3))
        np.testing.assert_array_equal(world.free, measured.free)
        assert perception.frame.camera.shape == model.camera_for(SCENARIO.camera.camera).shape


def test_noise_std_is_a_gaussian_axial_model():
    kwargs = {"min_range": 0.05, "max_range": 20.0}
    args = (SCENARIO.obstacles, SCENARIO.cones, 0.25, SCENARIO.camera.camera)
    t, state = STATES[2]
    legacy = DepthPerception(*args, noise_std=0.03, rng=8, **kwargs)
    model = DepthPerception(*args, sensor=AxialNoise(0.03, 0.0), rng=8, **kwargs)
    legacy.scan(state, t)
    model.scan(state, t)
    np.testing.assert_array_equal(legacy.frame.depth, model.frame.depth)
    clean = DepthPerception(*args, **kwargs)
    clean.scan(state, t)
    hit = np.isfinite(clean.frame.depth) & np.isfinite(legacy.frame.depth)
    spread = np.std(legacy.frame.depth[hit] - clean.frame.depth[hit])
    assert spread == pytest.approx(0.03, rel=0.05)
    with pytest.raises(InputError, match="seed"):
        DepthPerception(*args, sensor=parse_sensor("d435"), **kwargs)


def _scenario_with_camera(tmp_path, camera):
    data = yaml.safe_load(builtin_scenario("fig08_single").read_text())
    data["camera"] = {**data.get("camera", {}), **camera}
    data["duration"] = 2.0
    return write_yaml(tmp_path, data)


def test_scenario_camera_sensor_reaches_the_flight(tmp_path):
    path = _scenario_with_camera(
        tmp_path,
        {
            "sensor": ["kinect_v1", {"type": "resolution", "width": 160, "height": 120}],
            "preprocess": [{"type": "median", "ksize": 3}],
        },
    )
    scenario = load_scenario(path)
    assert [m.type for m in scenario.camera.sensor.models][-1] == "resolution"
    perception = build_perception(scenario, "depth")
    assert isinstance(perception.sensor.models[-1], Resolution)
    assert perception.preprocess.label == "median:3"
    frames = []
    simulate(scenario, "vcone", perception, on_step=lambda r: frames.append(r.frame))
    shot = [f for f in frames if f is not None]
    assert shot and all(f.depth.shape == (120, 160) for f in shot)


@pytest.mark.parametrize(
    ("camera", "message"),
    [
        ({"sensor": [{"type": "dropout", "rate": 2}]}, "camera.sensor[0].rate: must be <= 1.0"),
        ({"sensor": "resolution:300x200"}, "camera.sensor: 300x200 is not the 640x480 image"),
        ({"preprocess": ["median:4"]}, "camera.preprocess[0]: 'median:4': ksize must be 3, 5 or 7"),
    ],
)
def test_scenario_camera_sensor_errors_name_the_field(tmp_path, camera, message):
    path = _scenario_with_camera(tmp_path, camera)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert f"{path}: {message}" in str(err.value)


# ----------------------------------------------------------------------------- closed loop
def test_closed_loop_rows_and_resume(tmp_path):
    short = replace(SCENARIO, duration=3.0)
    plan = ClosedLoop((short,), ("vcone",), ("none", "kinect_v1"), ("none",), (0, 1))
    rows = run_closed_loop(plan, tmp_path)
    assert [(r["sensor"], r["seed"]) for r in rows] == [
        ("none", "0"), ("none", "1"), ("kinect_v1", "0"), ("kinect_v1", "1"),
    ]  # fmt: skip
    assert all(r["outcome"] == "timeout" and r["steps"] == "30" for r in rows)
    again = run_closed_loop(plan, tmp_path, resume=True)
    assert again == rows
    assert "## Closed loop on the degraded camera" in (tmp_path / "report.md").read_text()
    with pytest.raises(InputError, match=r"planners\[0\]: must be vcone or vcone-modified"):
        ClosedLoop((short,), ("wsg",)).flights()


# ----------------------------------------------------------------------------- CLI, pipeline
def test_cli_accuracy_writes_the_report(tmp_path, capsys):
    out = tmp_path / "acc"
    code, stdout, err = run_cli(
        capsys, "accuracy", "fig08_single", "--sensor", "none,d435", "--noise-scales", "1,2",
        "--filter", "none,median", "--every", "100", "--boundaries", "24", "--out", str(out),
        "-q",
    )  # fmt: skip
    assert code == 0, err
    rows = rows_of(out / "accuracy.csv")
    assert {r["sensor"] for r in rows} == {"none", "d435"}
    assert {int(r["boundaries"]) for r in rows} == {4 * 24}  # the cone option reached the scan
    assert "d435: best preprocessing" in stdout and (out / "report.md").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sensor", "kinect"], "vcnav: error: --sensor: unknown sensor 'kinect'"),
        (["--filter", "median:4"], "vcnav: error: --filter: 'median:4': ksize must be 3, 5 or 7"),
        (["--noise-scales", "a"], "vcnav: error: --noise-scales: must be comma-separated numbers"),
        (["--reference", "exact", "--every", "0"], "vcnav: error: --every: must be >= 1"),
    ],
)
def test_cli_accuracy_bad_input_is_one_line(tmp_path, capsys, args, message):
    code, _, err = run_cli(capsys, "accuracy", "fig08_single", *args, "--out", str(tmp_path))
    assert code == 2
    assert err.startswith(message) and err.count("\n") == 1


def test_cli_accuracy_says_which_frames_of_a_recording_it_leaves_out(tmp_path, capsys, caplog):
    """A recorded frame that cannot be read, or that has no pose, is not scored: the run
    goes on, and says so on stderr, in ``accuracy.json`` (``warnings``) and in
    ``report.md``, naming the frame, its file and its reason, or the flags that help."""
    from vcnav_perception.camera.depth_io import write_depth_png

    seq = tmp_path / "seq"
    (seq / "depth").mkdir(parents=True)
    wall = np.full((60, 80), 2.0, dtype=np.float32)  # a wall 2 m ahead, seen five times
    for i in range(5):
        write_depth_png(seq / "depth" / f"{i}.png", wall, 1000.0)
    (seq / "depth" / "2.png").write_bytes((seq / "depth" / "2.png").read_bytes()[:80])
    # four poses for five frames: the last frame has none
    (seq / "pose.txt").write_text("".join(f"0 {0.01 * i} 0 0 0 0 1\n" for i in range(4)))
    out = tmp_path / "acc"
    with caplog.at_level(logging.WARNING, logger="vcnav"):
        code, _, err = run_cli(
            capsys, "accuracy", str(seq), "--intrinsics", "60,60,39.5,29.5", "--depth-scale",
            "1000", "--cone-height", "1.5", "--boundaries", "12", "--out", str(out), "-q",
        )  # fmt: skip
    assert code == 0, err
    err = caplog.text
    assert sorted({r["frame"] for r in rows_of(out / "accuracy.csv")}) == ["0", "1", "3"]
    unread = "1 of 5 frames cannot be read and are left out of the scores (frame 2 ("
    unposed = "1 of 5 frames have no pose and are left out of the reference and the scores"
    assert unread in err and "2.png): cannot decode: truncated PNG" in err
    assert unposed in err and "(frames 4)" in err and "--poses, --pose-tolerance" in err
    warnings = yaml.safe_load((out / "accuracy.json").read_text())["warnings"]
    assert len(warnings) == 2 and unread in warnings[0] and unposed in warnings[1]
    report = (out / "report.md").read_text()
    assert "3 frames, 3 rows" in report and f"**Left out:** {warnings[0]}." in report


def test_cli_accuracy_on_a_recording_without_poses_names_the_flag(tmp_path, capsys):
    from vcnav_perception.camera.depth_io import write_depth_png

    seq = tmp_path / "seq"
    seq.mkdir()
    for i in range(2):
        write_depth_png(seq / f"{i}.png", np.full((60, 80), 2.0, dtype=np.float32), 1000.0)
    code, _, err = run_cli(
        capsys, "accuracy", str(seq), "--intrinsics", "60,60,39.5,29.5", "--depth-scale",
        "1000", "--out", str(tmp_path / "acc"), "-q",
    )  # fmt: skip
    errors = [line for line in err.splitlines() if line.startswith("vcnav: error: ")]
    assert code == 2 and len(errors) == 1 and "Traceback" not in err, err
    assert f"{seq}: has no frame with both a depth image and a pose" in errors[0]
    assert "(--poses FILE, --pose-tolerance)" in err


def test_cli_exact_reference_needs_a_scenario(tmp_path, capsys):
    (tmp_path / "seq").mkdir()
    code, _, err = run_cli(capsys, "accuracy", str(tmp_path / "seq"), "--reference", "exact",
                           "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 2 and "an exact reference needs the true meshes" in err


def test_pipeline_accuracy_job_end_to_end(tmp_path, capsys):
    pipeline = {
        "name": "small",
        "jobs": [
            {
                "accuracy": {
                    "source": "fig08_single",
                    "duration": 4.0,
                    "every": 10,
                    "sensors": ["none", "kinect_v1"],
                    "filters": ["none"],
                    "closed_loop": {"planners": ["vcone"], "sensors": ["d435"], "seeds": [0]},
                    "out": "acc",
                }
            }
        ],
    }
    path = write_yaml(tmp_path, pipeline, "small.yaml")
    code, _, err = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "out"), "-q")
    assert code == 0, err
    rows = rows_of(tmp_path / "out" / "acc" / "accuracy.csv")
    assert len(rows) == 4 * 2  # 40 steps, every 10th, two sensors
    flights = rows_of(tmp_path / "out" / "acc" / "closed_loop.csv")
    assert [(f["scenario"], f["sensor"]) for f in flights] == [("fig08-single", "d435")]


def test_pipeline_accuracy_errors_name_the_field(tmp_path, capsys):
    job = {"source": "fig08_single", "sensors": ["none", "kinect"]}
    path = write_yaml(tmp_path, {"jobs": [{"accuracy": job}]}, "bad.yaml")
    code, _, err = run_cli(capsys, "run", str(path))
    assert code == 2
    assert f"{path}: jobs[0].accuracy.sensors[1]: unknown sensor 'kinect'" in err


def test_shipped_benchmark_pipeline_is_valid(monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(
        "vcnav_perception.evaluation.accuracy.AccuracyJob.run",
        lambda self, **kw: ran.append(self) or Path(),
    )
    code, _, err = run_cli(capsys, "run", "perception_benchmark", "-q")
    assert code == 0, err
    (job,) = ran
    assert job.source.kind == "exact" and len(job.sweep.configurations()) > 50
    assert job.closed_loop is not None and len(job.closed_loop.flights()) <= 24


STATIC = {
    "name": "static-pair",
    "duration": 8.0,
    "uav": {"start": [0, 0, 5], "heading": [1, 0, 0], "goal": [20, 0, 5]},
    "obstacles": [
        {"name": "ball", "mesh": "sphere", "scale": 1.0, "position": [6, 0.4, 5]},
        {"name": "post", "mesh": "box", "scale": [1.0, 1.0, 4.0], "position": [9, -1.0, 5]},
    ],
}


@pytest.mark.slow
def test_cli_accuracy_on_a_recorded_static_sequence_against_its_tsdf_reference(tmp_path, capsys):
    scenario = write_yaml(tmp_path, STATIC)
    rec, out = tmp_path / "rec", tmp_path / "acc"
    code, _, err = run_cli(
        capsys, "simulate", str(scenario), "--record", str(rec), "--record-every", "4",
        "--no-plots", "--out", str(tmp_path / "run"), "-q",
    )  # fmt: skip
    assert code == 0, err
    code, _, err = run_cli(
        capsys, "accuracy", str(rec), "--filter", "none,median", "--voxel", "0.04",
        "--out", str(out), "-q",
    )  # fmt: skip
    assert code == 0, err
    rows = rows_of(out / "accuracy.csv")
    assert {r["reference"] for r in rows} == {"tsdf"} and len(rows) == 2 * 20
    ideal = summarise(r for r in rows if r["filter"] == "none")[0]
    assert ideal["tp"] > 100 and ideal["tn"] > 100  # both classes judged where it covers
    assert ideal["agreement"] > 0.98, ideal
    assert 0.05 < ideal["coverage"] < 1.0  # the open sky is not covered
    assert (out / "accuracy_per_frame.png").stat().st_size > 10_000


def test_a_recorded_sequence_is_told_from_a_scenario_by_one_rule(tmp_path):
    """``vcnav accuracy`` and a pipeline's job share :func:`recorded_sequence`: a folder, a
    bag, a depth image or a glob is a recording (relative to the pipeline's folder first), a
    ``.yaml`` file or a built-in name a scenario."""
    from vcnav_perception.evaluation.accuracy import recorded_sequence

    (tmp_path / "rec").mkdir()
    (tmp_path / "run.bag").write_bytes(b"")
    (tmp_path / "s.yaml").write_text("name: s\n")
    assert recorded_sequence(str(tmp_path / "rec")) == str(tmp_path / "rec")
    assert recorded_sequence(str(tmp_path / "run.bag")) == str(tmp_path / "run.bag")
    assert recorded_sequence("rec", tmp_path) == str(tmp_path / "rec")
    assert recorded_sequence("frames/*.png", tmp_path) == str(tmp_path / "frames/*.png")
    assert recorded_sequence(str(tmp_path / "s.yaml")) is None
    assert recorded_sequence("fig08_single", tmp_path) is None
    assert recorded_sequence(["not", "a", "path"]) is None


def test_closed_loop_defaults_are_the_same_on_the_command_line_and_in_a_pipeline(tmp_path):
    """One home for the closed loop's planners and seeds: ``vcnav accuracy`` flies what a
    pipeline's ``closed_loop: {}`` flies."""
    from vcnav_perception._shared.config import Fields
    from vcnav_perception.cli.commands import _build_parser
    from vcnav_perception.evaluation.accuracy import (
        CLOSED_LOOP_PLANNERS,
        CLOSED_LOOP_SEEDS,
        Sweep,
        closed_loop_from_fields,
    )

    args = _build_parser().parse_args(["accuracy", "fig08_single"])
    assert tuple(args.planners.split(",")) == CLOSED_LOOP_PLANNERS
    assert tuple(int(s) for s in args.seeds.split(",")) == CLOSED_LOOP_SEEDS
    plan = closed_loop_from_fields(
        Fields({}, None, "closed_loop"), [load_scenario("fig08_single")], Sweep()
    )
    assert plan.planners == CLOSED_LOOP_PLANNERS and plan.seeds == CLOSED_LOOP_SEEDS


@pytest.mark.slow
def test_pipeline_accuracy_job_reads_what_the_cli_reads(tmp_path, capsys):
    """A pipeline's accuracy job takes a recording as ``vcnav accuracy`` does (here a glob of
    depth images with an intrinsics file, not only a folder) and scores the same rows."""
    scenario = write_yaml(tmp_path, STATIC)
    rec = tmp_path / "rec"
    code, _, err = run_cli(
        capsys, "simulate", str(scenario), "--record", str(rec), "--record-every", "8",
        "--no-plots", "--out", str(tmp_path / "run"), "-q",
    )  # fmt: skip
    assert code == 0, err
    images = sorted(p.name for p in (rec / "depth").iterdir())
    glob = str(rec / "depth" / "*.png")
    intrinsics = rec / "camera.yaml"
    poses = rec / "groundtruth.txt"
    code, _, err = run_cli(
        capsys, "accuracy", glob, "--intrinsics", str(intrinsics), "--depth-scale", "5000",
        "--zero", "far", "--poses", str(poses), "--voxel", "0.05", "--out", str(tmp_path / "cli"),
        "-q",
    )  # fmt: skip
    assert code == 0, err
    job = {
        "source": glob, "intrinsics": str(intrinsics), "depth_scale": 5000, "zero": "far",
        "poses": str(poses), "voxel_size": 0.05, "out": "acc",
    }  # fmt: skip
    path = write_yaml(tmp_path, {"name": "rec", "jobs": [{"accuracy": job}]}, "p.yaml")
    code, _, err = run_cli(capsys, "run", str(path), "--out", str(tmp_path / "pipe"), "-q")
    assert code == 0, err
    drop = ("seconds",)
    cli = [
        {k: v for k, v in r.items() if k not in drop}
        for r in rows_of(tmp_path / "cli" / "accuracy.csv")
    ]
    pipe = [
        {k: v for k, v in r.items() if k not in drop}
        for r in rows_of(tmp_path / "pipe" / "acc" / "accuracy.csv")
    ]
    assert len(cli) == len(images) > 0 and pipe == cli
