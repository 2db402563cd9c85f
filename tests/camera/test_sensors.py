"""Depth-sensor models (vcnav_perception/camera/sensors.py): each model's statistics against its
definition, with tolerances from the sample size (a false failure has probability ~1e-6 per
check), the presets against their sources, geometry models against analytic scenes, and the
configuration forms."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import stats

from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.rendering import render_depth
from vcnav_perception.camera.sensors import (
    AXIAL_NOISE_PRESETS,
    AxialNoise,
    DisparityQuantisation,
    Dropout,
    FlyingPixels,
    GrazingIncidence,
    Ideal,
    Quantisation,
    RangeLimits,
    Resolution,
    SensorChain,
    Shadow,
    fit_axial_noise,
    incidence_cosine,
    parse_sensor,
    sensor_from_config,
)
from vcnav_perception.world.geometry import rotation_from_euler_deg

VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
ALPHA = 1e-6  # two-sided false-failure probability of each statistical check


def wall(z: float, camera: PinholeCamera = VGA) -> np.ndarray:
    return np.full(camera.shape, z, dtype=np.float32)


# ----------------------------------------------------------------------------- axial noise
@pytest.mark.parametrize("preset", sorted(AXIAL_NOISE_PRESETS))
@pytest.mark.parametrize("z", [1.0, 3.0])
def test_axial_noise_standard_deviation_matches_the_model(preset, z):
    model = AxialNoise.preset(preset)
    noisy, _ = model.apply(wall(z), VGA, np.random.default_rng(7))
    sample = noisy.astype(np.float64).ravel() - z
    n = sample.size
    sigma = float(model.sigma(z))
    # (n - 1) s^2 / sigma^2 ~ chi2(n - 1); the mean ~ N(0, sigma^2 / n)
    lo, hi = stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], n - 1)
    var = np.var(sample, ddof=1)
    assert lo <= (n - 1) * var / sigma**2 <= hi, (np.sqrt(var), sigma)
    bound = stats.norm.isf(ALPHA / 2) * sigma / np.sqrt(n) + 2e-7 * z  # + float32 rounding
    assert abs(np.mean(sample)) <= bound


def test_noise_scale_multiplies_sigma_and_zero_scale_is_exact():
    base = AxialNoise.preset("d435")
    assert np.isclose(base.with_noise_scale(2.5).sigma(3.0), 2.5 * base.sigma(3.0))
    out, _ = base.with_noise_scale(0.0).apply(wall(2.0), VGA, 0)
    assert np.all(out == np.float32(2.0))


def test_kinect_preset_is_the_relative_least_squares_fit_of_nguyen_et_al():
    a, b = fit_axial_noise(lambda z: 0.0012 + 0.0019 * (z - 0.4) ** 2, 0.8, 4.0)
    preset_a, preset_b = AXIAL_NOISE_PRESETS["kinect_v1"]
    assert preset_a == pytest.approx(a, rel=0.02)
    assert preset_b == pytest.approx(b, rel=0.01)
    # within the documented 14 % of the published curve over the operating range
    z = np.linspace(0.8, 4.0, 200)
    curve = 0.0012 + 0.0019 * (z - 0.4) ** 2
    assert np.max(np.abs(preset_a + preset_b * z**2 - curve) / curve) < 0.15
    # and within 5 % of Khoshelham & Oude Elberink's b = (m / f b) sigma_d
    assert preset_b == pytest.approx(2.85e-5 * 100 * 0.5, rel=0.06)


def test_d435_preset_is_intels_rms_formula():
    focal = (848 / 2) / np.tan(np.radians(90.0) / 2)
    assert focal == pytest.approx(424.0)
    a, b = AXIAL_NOISE_PRESETS["d435"]
    assert a == 0.0
    assert b == pytest.approx(0.08 / (focal * 0.050), rel=0.002)


def test_noise_never_makes_a_measurement_out_of_an_invalid_or_no_return_pixel():
    depth = wall(2.0)
    depth[:10] = np.nan
    depth[10:20] = np.inf
    out, _ = AxialNoise(0.01, 0.01).apply(depth, VGA, 3)
    assert np.all(np.isnan(out[:10])) and np.all(np.isposinf(out[10:20]))
    # near the camera, noise pushes some depths to <= 0: those become invalid, never negative
    out, _ = AxialNoise(0.05, 0.0).apply(wall(0.1), VGA, 3)
    assert np.all(np.isnan(out) | (out > 0)) and np.any(np.isnan(out))


# ----------------------------------------------------------------------------- quantisation
def test_millimetre_quantisation_rounds_to_the_nearest_millimetre():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.2, 8.0, VGA.shape).astype(np.float32)
    out, _ = Quantisation(0.001).apply(depth, VGA)
    mm = out.astype(np.float64) * 1000.0
    assert np.allclose(mm, np.round(mm), atol=1e-3)
    assert np.max(np.abs(out.astype(np.float64) - depth)) <= 0.0005 + 1e-6
    out, _ = Quantisation(0.001).apply(np.full(VGA.shape, 0.0004, np.float32), VGA)
    assert np.all(np.isnan(out))  # rounds to 0: invalid


def test_disparity_steps_give_inverse_depth_multiples_and_kinect_resolution():
    model = DisparityQuantisation(580.0, 0.075, 1.0 / 8.0)
    q = model.inverse_depth_step
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 6.0, VGA.shape).astype(np.float32)
    out, _ = model.apply(depth, VGA)
    levels = 1.0 / (q * out.astype(np.float64))
    assert np.allclose(levels, np.round(levels), atol=1e-3)
    assert np.all(np.abs(1.0 / out.astype(np.float64) - 1.0 / depth) <= q / 2 + 1e-6)
    # the depth step at 5 m is q z^2 = 7.2 cm: Khoshelham & Oude Elberink's "about 7 cm"
    assert q * 5.0**2 == pytest.approx(0.0718, abs=0.001)
    # disparity 0 is no return
    out, _ = model.apply(np.full(VGA.shape, 1e6, np.float32), VGA)
    assert np.all(np.isposinf(out))


# ----------------------------------------------------------------------------- invalid pixels
@pytest.mark.parametrize("rate", [0.02, 0.3])
def test_dropout_rate_matches_within_binomial_bounds(rate):
    depth = wall(2.0)
    depth[:40] = np.inf  # no-return pixels are not dropped
    depth[40:60] = np.nan
    out, _ = Dropout(rate).apply(depth, VGA, np.random.default_rng(11))
    candidates = int(np.count_nonzero(np.isfinite(depth)))
    dropped = int(np.count_nonzero(np.isnan(out[60:])))
    lo = stats.binom.ppf(ALPHA / 2, candidates, rate)
    hi = stats.binom.isf(ALPHA / 2, candidates, rate)
    assert lo <= dropped <= hi, (dropped / candidates, rate)
    assert np.all(np.isposinf(out[:40])) and np.all(np.isnan(out[40:60]))
    kept = ~np.isnan(out[60:])
    assert np.all(out[60:][kept] == np.float32(2.0))


def test_range_limits_near_invalid_far_no_return_or_invalid():
    depth = np.array([[0.1, 0.5, 3.0, 5.0, np.inf, np.nan]], dtype=np.float32)
    cam = PinholeCamera(6, 1, 5.0, 5.0, 2.5, 0.0)
    out, _ = RangeLimits(0.3, 4.0).apply(depth, cam)
    assert np.isnan(out[0, 0]) and out[0, 1] == np.float32(0.5) and out[0, 2] == np.float32(3.0)
    assert np.isposinf(out[0, 3]) and np.isposinf(out[0, 4]) and np.isnan(out[0, 5])
    out, _ = RangeLimits(0.3, 4.0, "invalid").apply(depth, cam)
    assert np.all(np.isnan(out[0, [0, 3, 4, 5]]))  # a raw sensor cannot tell far from nothing


def _tilted_plane(angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Depth of a large plane 3 m ahead turned by ``angle_deg`` about the camera's y axis,
    and its unit normal in the camera frame."""
    plane = trimesh.creation.box(extents=(60.0, 60.0, 0.01))
    rotation = rotation_from_euler_deg([0.0, angle_deg, 0.0])
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = [0.0, 0.0, 3.0]
    plane.apply_transform(pose)
    return render_depth([plane], VGA, np.eye(4)), rotation @ np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize("angle_deg", [55.0, 70.0])
def test_grazing_incidence_invalidates_steep_pixels_only(angle_deg):
    depth, normal = _tilted_plane(angle_deg)
    model = GrazingIncidence(max_angle_deg=65.0)
    out, _ = model.apply(depth, VGA)
    cos = np.abs(VGA.pixel_directions @ normal)
    incidence = np.degrees(np.arccos(cos))
    seen = np.isfinite(depth)
    steep = seen & (incidence > 65.5)
    mild = seen & (incidence < 64.5)
    assert steep.sum() > 10000 and mild.sum() > 10000  # both sides of the limit are in view
    assert np.all(np.isnan(out[steep]))
    assert np.all(np.isfinite(out[mild]))


def test_shadow_width_and_side_match_the_baseline_geometry():
    z_near, z_far, baseline = 1.0, 3.0, 0.075
    depth = wall(z_far)
    depth[:, 300:400] = z_near  # a fronto-parallel board in front of a wall
    width = VGA.fx * baseline * (1.0 / z_near - 1.0 / z_far)  # 16.85 px
    for b, side in ((baseline, slice(250, 300)), (-baseline, slice(400, 450))):
        hidden = Shadow(b).shadowed(depth, VGA)
        counts = np.count_nonzero(hidden, axis=1)
        assert np.all(np.abs(counts - width) <= 1.0), (counts.min(), counts.max(), width)
        assert np.count_nonzero(hidden[:, side]) == np.count_nonzero(hidden)  # beside the board
    out, _ = Shadow(baseline).apply(depth, VGA)
    np.testing.assert_array_equal(np.isnan(out), Shadow(baseline).shadowed(depth, VGA))
    # a plain wall casts no shadow
    assert not Shadow(baseline).shadowed(wall(2.0), VGA).any()


def test_flying_pixels_mix_the_two_sides_of_edges_at_the_given_rate():
    depth = wall(2.0)
    depth[:, :320] = 1.0  # a vertical depth step at column 320
    model = FlyingPixels(min_jump=0.5, rate=0.5)
    edge, _, _ = model.edges(depth)
    assert np.array_equal(np.flatnonzero(edge.any(axis=0)), [319, 320])
    out, _ = model.apply(depth, VGA, np.random.default_rng(5))
    changed = out != depth
    assert not changed[~edge].any()
    n = int(edge.sum())
    k = int(changed.sum())
    assert stats.binom.ppf(ALPHA / 2, n, 0.5) <= k <= stats.binom.isf(ALPHA / 2, n, 0.5)
    w = out[changed].astype(np.float64) - 1.0  # the mixing weight, U(0, 1)
    assert np.all((w >= 0) & (w <= 1))
    assert abs(np.mean(w) - 0.5) <= stats.norm.isf(ALPHA / 2) * np.sqrt(1 / 12 / k)
    # against no return nothing is mixed
    far = wall(2.0)
    far[:, :320] = np.inf
    assert not model.edges(far)[0].any()


# ----------------------------------------------------------------------------- resolution
@pytest.mark.parametrize("size", [(320, 240), (160, 120)])
def test_lower_resolution_is_exactly_what_its_camera_renders(size):
    scene = [
        trimesh.creation.icosphere(radius=0.7).apply_translation([0.4, -0.2, 2.5]),
        trimesh.creation.box(extents=(1.0, 3.0, 0.5)).apply_translation([-1.2, 0.3, 4.0]),
    ]
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    pose[:3, :3] = np.eye(3)
    full = render_depth(scene, VGA, pose)
    model = Resolution(*size)
    low, cam = model.apply(full, VGA)
    expected = model.camera_for(VGA)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (expected.fx, expected.fy, expected.cx, expected.cy)
    assert low.shape == (size[1], size[0]) == cam.shape
    direct = render_depth(scene, cam, pose)
    both = np.isfinite(direct)
    assert np.array_equal(both, np.isfinite(low))
    np.testing.assert_allclose(low[both], direct[both], rtol=1e-5)
    # the same field of view to within half a source pixel at every image edge
    k = VGA.width // size[0]
    for lo_src, lo_new in (
        ((-0.5 - VGA.cx) / VGA.fx, (-0.5 - cam.cx) / cam.fx),
        ((VGA.width - 0.5 - VGA.cx) / VGA.fx, (cam.width - 0.5 - cam.cx) / cam.fx),
    ):
        assert abs(lo_src - lo_new) <= 0.5 * k / VGA.fx + 1e-12


def test_resolution_must_divide_the_image():
    with pytest.raises(InputError, match="integer factor"):
        Resolution(300, 240).apply(wall(2.0), VGA)


# ----------------------------------------------------------------------------- chains
def test_a_chain_is_its_models_in_order_with_one_generator():
    models = (AxialNoise(0.01, 0.002), Dropout(0.1), Quantisation(0.001), Resolution(320, 240))
    chain = SensorChain(models)
    assert chain.is_random and not Quantisation().is_random
    out, cam = chain.apply(wall(2.5), VGA, np.random.default_rng(9))
    rng = np.random.default_rng(9)
    ref, ref_cam = wall(2.5), VGA
    for m in models:
        ref, ref_cam = m.apply(ref, ref_cam, rng)
    np.testing.assert_array_equal(out, ref)
    assert cam.shape == ref_cam.shape == (240, 320)
    again, _ = chain.apply(wall(2.5), VGA, 9)
    np.testing.assert_array_equal(out, again)


@pytest.mark.parametrize(
    "spec",
    [
        "kinect_v1",
        "d435",
        "dropout:0.2",
        "grazing:60",
        "shadow:0.05",
        "flying_pixels:0.05",
        "quantise:0.001",
        "max_range:2.5",
        "min_range:1.0",
        "gaussian:0.02",
        "resolution:320x240",
    ],
)
def test_no_model_makes_invalid_pixels_valid(spec):
    depth, _ = _tilted_plane(40.0)
    depth[100:140, 200:260] = np.nan
    model = parse_sensor(spec)
    out, cam = model.apply(depth, VGA, 0)
    before, _ = Resolution(cam.width, cam.height).apply(depth, VGA) if cam != VGA else (depth, VGA)
    assert np.all(np.isnan(out[np.isnan(before)]))


def test_random_models_need_a_seed_and_images_are_checked():
    with pytest.raises(InputError, match="seed"):
        Dropout(0.1).apply(wall(2.0), VGA)
    Quantisation().apply(wall(2.0), VGA)  # deterministic: no seed needed
    with pytest.raises(InputError, match="depth"):
        Ideal().apply(np.zeros((4, 4), np.float32), VGA)
    with pytest.raises(InputError, match="float"):
        Ideal().apply(np.ones(VGA.shape, np.uint16), VGA)
    with pytest.raises(InputError, match="negative"):
        Ideal().apply(-wall(1.0), VGA)


# ----------------------------------------------------------------------------- configuration
def test_short_forms_and_config_lists_build_the_same_models():
    short = parse_sensor("kinect_v1:2+dropout:0.05+resolution:320x240")
    types = [m.type for m in short.models]
    assert types == ["range", "shadow", "axial_noise", "disparity_step", "dropout", "resolution"]
    assert short.models[2].scale == 2.0
    listed = sensor_from_config(
        [
            {"type": "preset", "name": "kinect_v1", "noise_scale": 2},
            {"type": "dropout", "rate": 0.05},
            {"type": "resolution", "width": 320, "height": 240},
        ]
    )
    assert listed.config == short.config
    mixed = sensor_from_config(["d435", {"type": "axial_noise", "preset": "d435", "scale": 0.5}])
    assert mixed.models[-1] == AxialNoise(0.0, AXIAL_NOISE_PRESETS["d435"][1], 0.5)
    assert isinstance(sensor_from_config(None), Ideal) and parse_sensor("none").models == ()
    ranged = sensor_from_config([{"type": "range", "min": 0.5, "max": float("inf")}])
    assert ranged == RangeLimits(0.5, float("inf"))


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([{"type": "dropout", "rate": 2}], "s.yaml: camera.sensor[0].rate: must be <= 1.0"),
        ([{"type": "dropout", "rate": 0.1, "rat": 1}], "camera.sensor[0].rat: unknown key"),
        ([{"type": "noise"}], "camera.sensor[0].type: must be one of"),
        ([{"type": "shadow", "baseline": 0}], "camera.sensor[0].baseline: must be a finite"),
        ([{"type": "preset", "name": "kinect"}], "camera.sensor[0].name: must be one of"),
        (["kinect_v1+dropout:x"], "camera.sensor[0]: 'dropout:x': dropout needs a number"),
        ("resolution:320", "camera.sensor: 'resolution:320': resolution is WIDTHxHEIGHT"),
        ({"type": "dropout"}, "camera.sensor: must be a list"),
    ],
)
def test_config_errors_name_the_file_and_field(value, message):
    with pytest.raises(InputError) as err:
        sensor_from_config(value, file="s.yaml", field="camera.sensor")
    assert message in str(err.value)


def test_unknown_short_form_names_the_option():
    with pytest.raises(InputError, match=r"^--sensor: unknown sensor 'kinectv1'"):
        parse_sensor("kinectv1")


# --------------------------------------------------------------------------- published figures
def _depth_error(model, z: float) -> np.ndarray:
    """The error (m) the sensor model puts on a flat wall at z-depth ``z`` (640x480)."""
    cam = PinholeCamera(640, 480, 580.0, 580.0, 319.5, 239.5)
    depth, _ = model.apply(np.full(cam.shape, z, np.float32), cam, np.random.default_rng(7))
    finite = np.isfinite(depth)
    assert finite.mean() > 0.99
    return depth[finite].astype(np.float64) - z


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0, 4.0])
def test_kinect_v1_axial_sigma_follows_nguyen_2012(z):
    """Nguyen, Izadi & Lovell (3DIMPVT 2012): sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m,
    about 6.1 mm at 2 m; the preset's axial noise, measured on its output, within 10 %."""
    from vcnav_perception.camera.sensors import AxialNoise

    published = 0.0012 + 0.0019 * (z - 0.4) ** 2
    measured = float(np.std(_depth_error(AxialNoise.preset("kinect_v1"), z)))
    assert measured == pytest.approx(published, rel=0.10)
    if z == 2.0:
        assert 5.5e-3 < measured < 6.7e-3


def test_d435_depth_rms_error_below_two_percent_at_two_metres():
    """Intel's stated figure for the D435: depth RMS error < 2 % at 2 m; the whole preset
    (noise, shadows, quantisation) on a flat wall at 2 m."""
    error = _depth_error(parse_sensor("d435"), 2.0)
    rms = float(np.sqrt(np.mean(error**2)))
    assert rms / 2.0 < 0.02
    # and it is the white paper's own figure z^2 s / (f B), s = 0.08 px, f = 424 px, B = 50 mm
    assert rms == pytest.approx(2.0**2 * 0.08 / (424.0 * 0.05), rel=0.05)


# ----------------------------------------------------------------------------- the fast paths
def _blocky_scene(seed: int) -> np.ndarray:
    """A VGA z-depth image of boards at random depths (0.2-9 m) over a far wall, with holes
    (NaN) and no-return patches (+inf): many depth edges of every width."""
    rng = np.random.default_rng(seed)
    depth = wall(float(rng.uniform(4.0, 9.0)))
    for _ in range(25):
        v, u = rng.integers(0, 480), rng.integers(0, 640)
        h, w = rng.integers(3, 120), rng.integers(1, 160)
        depth[v : v + h, u : u + w] = rng.uniform(0.2, 6.0)
    for value in (np.nan, np.inf):
        for _ in range(6):
            v, u = rng.integers(0, 480), rng.integers(0, 640)
            depth[v : v + rng.integers(1, 40), u : u + rng.integers(1, 60)] = value
    return depth


def _shadowed_by_definition(depth: np.ndarray, camera: PinholeCamera, baseline: float):
    """``min_{u' > u} (u' - d(u')) < u - d(u)`` with a running minimum over the whole row
    (the model's definition, written plainly)."""
    z = np.asarray(depth, dtype=np.float64)
    flip = baseline * camera.fx < 0
    if flip:
        z = z[:, ::-1]
    finite = np.isfinite(z)
    u = np.arange(z.shape[1], dtype=np.float64)
    disparity = np.abs(camera.fx * baseline) / np.where(finite, z, np.inf)
    landing = np.where(np.isnan(z), np.inf, u[None, :] - disparity)
    right = np.minimum.accumulate(landing[:, ::-1], axis=1)[:, ::-1]
    nearest_right = np.full_like(right, np.inf)
    nearest_right[:, :-1] = right[:, 1:]
    hidden = finite & (nearest_right < landing - 1e-9)
    return hidden[:, ::-1] if flip else hidden


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("baseline", [0.05, -0.075, 0.6])
def test_shadow_windowed_minimum_hides_exactly_the_pixels_of_the_definition(seed, baseline):
    depth = _blocky_scene(seed)
    hidden = Shadow(baseline).shadowed(depth, VGA)
    expected = _shadowed_by_definition(depth, VGA, baseline)
    assert expected.sum() > 1000  # the scene has shadows to find
    np.testing.assert_array_equal(hidden, expected)


@pytest.mark.parametrize("seed", [0, 5, 9])
def test_axial_noise_draws_and_rounds_as_its_formula(seed):
    """Same draws in the same order, same float64 roundings: ``z + N(0, 1) sigma(z)``."""
    depth = _blocky_scene(seed)
    model = AxialNoise(3.3e-4, 1.5e-3, scale=2.5)
    out, _ = model.apply(depth, VGA, np.random.default_rng(seed))
    hit = np.isfinite(depth)
    z = depth[hit].astype(np.float64)
    noisy = z + np.random.default_rng(seed).standard_normal(z.size) * model.sigma(z)
    expected = depth.copy()
    expected[hit] = np.where(noisy > 0, noisy, np.nan)
    assert out.tobytes() == expected.tobytes()


@pytest.mark.parametrize("seed", [0, 4])
def test_quantisations_round_as_their_formulas(seed):
    """In-place arithmetic, the same roundings: ``step round(z / step)`` and
    ``1 / (q round(1 / (q z)))``, bit for bit."""
    depth = _blocky_scene(seed)
    depth[:3, :] = 1e-4  # rounds to 0: invalid, or to no disparity: no return
    depth[3:6, :] = 1000.0
    hit = np.isfinite(depth)
    z = depth[hit].astype(np.float64)
    step = Quantisation(0.004)
    q = step.step * np.round(z / step.step)
    expected = depth.copy()
    expected[hit] = np.where(q > 0, q, np.nan)
    assert step.apply(depth, VGA)[0].tobytes() == expected.tobytes()
    disparity = DisparityQuantisation(580.0, 0.075, 1.0 / 8.0)
    q = disparity.inverse_depth_step
    levels = np.round(1.0 / (q * z))
    expected = depth.copy()
    with np.errstate(divide="ignore"):
        expected[hit] = np.where(levels > 0, 1.0 / (q * levels), np.inf)
    assert disparity.apply(depth, VGA)[0].tobytes() == expected.tobytes()


def _incidence_cosine_by_definition(depth: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """The (H, W, 3) form: back-projected points, one-sided tangents, ``np.cross``."""
    z = np.asarray(depth, dtype=np.float64)
    finite = np.isfinite(z)
    points = np.where(finite, z, 0.0)[..., None] * camera.pixel_rays
    points[~finite] = np.nan

    def one_sided(axis: int) -> np.ndarray:
        forward, backward = np.full_like(points, np.nan), np.full_like(points, np.nan)
        change_f, change_b = np.full(z.shape, np.inf), np.full(z.shape, np.inf)
        if z.shape[axis] > 1:
            lo, hi = [slice(None)] * 2, [slice(None)] * 2
            lo[axis], hi[axis] = slice(None, -1), slice(1, None)
            step = points[tuple(hi)] - points[tuple(lo)]
            with np.errstate(invalid="ignore"):
                change = np.abs(z[tuple(hi)] - z[tuple(lo)])
            change = np.where(np.isnan(change), np.inf, change)
            forward[tuple(lo)], backward[tuple(hi)] = step, step
            change_f[tuple(lo)], change_b[tuple(hi)] = change, change
        return np.where((change_f <= change_b)[..., None], forward, backward)

    normal = np.cross(one_sided(1), one_sided(0))
    norm = np.linalg.norm(normal, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs(np.einsum("hwi,hwi->hw", normal, camera.pixel_directions)) / norm
    return np.where(finite & (norm > 0), cos, np.nan)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_incidence_cosine_per_coordinate_is_the_cross_product_form_bit_for_bit(seed):
    depth = _blocky_scene(seed)
    expected = _incidence_cosine_by_definition(depth, VGA)
    assert np.isfinite(expected).sum() > 100_000
    assert incidence_cosine(depth, VGA).tobytes() == expected.tobytes()
    column, row = PinholeCamera(1, 5, 3.0, 3.0, 0.0, 2.0), PinholeCamera(7, 1, 3.0, 3.0, 3.0, 0.0)
    for camera in (column, row):  # one pixel wide or tall: no neighbour on that axis
        z = np.random.default_rng(seed).uniform(1.0, 2.0, camera.shape).astype(np.float32)
        got = incidence_cosine(z, camera)
        assert got.tobytes() == _incidence_cosine_by_definition(z, camera).tobytes()
