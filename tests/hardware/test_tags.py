"""AprilTag reading on synthetic frames: pose error under noise and blur, the registry, refusals, the buffer."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pallet_suite.hardware.camera.synthetic import SyntheticCamera, TagPlacement
from pallet_suite.hardware.deploy import camera_intrinsics
from pallet_suite.hardware.bench import bench_tag_accuracy
from pallet_suite.hardware.errors import TagError
from pallet_suite.hardware.motion.calibration import rot_z
from pallet_suite.hardware.sim.conveyor import SimulatedConveyor
from pallet_suite.hardware.tags.buffer import read_buffer
from pallet_suite.hardware.tags.accuracy import pose_errors
from pallet_suite.hardware.tags.detect import TagDetector
from pallet_suite.hardware.tags.registry import TagRegistry, load_registry
from pallet_suite.boxes import Box

# Stated bounds (edge-fitted corners, the default). Random poses of a 100 mm tag at 0.5-1.5 m, turned
# freely and tilted up to 29 deg, 640x480 area-sampled camera (f = 615 px); measured over 20 frames, seed 3:
#   clean (no noise, no blur):      median 0.016 mm, max 0.025 % of the depth, rotation p90 0.04 deg, max 0.11 deg
#   noisy (3 grey levels, blur 1):  median 0.041 mm, max 0.034 %,               rotation p90 0.19 deg, max 0.38 deg
# (60 frames: clean 0.018 mm / 0.08 deg p90, noisy 0.083 mm / 0.20 deg p90.) On the same 20 frames the
# AprilTag quad alone gives 0.30 / 0.51 mm median and 0.72 / 1.38 deg p90, subpixel refinement 3.2 /
# 7.0 mm and 1.2 / 1.2 deg. On the buffer (0.5 m, in-plane yaw) the pick pose is within 3 mm and 0.5 deg.
POSE_BOUNDS = {  # condition: (median mm, max relative, rotation p90 deg, rotation max deg)
    "clean": (0.05, 0.001, 0.15, 0.5),
    "noisy": (0.2, 0.002, 0.5, 1.0),
}
CORNER_BIAS_BOUND_PX = 0.02  # mean corner offset from the true projection (the AprilTag code's own: +0.42 px)
BENCH_SEEDS = (0, 1, 2)      # `pallet bench hardware --seed S`: measured p90 0.04-0.06 deg, median 0.008-0.010 mm
PICK_POSITION_BOUND_M = 0.003
PICK_YAW_BOUND_DEG = 0.5


@pytest.mark.parametrize("condition", sorted(POSE_BOUNDS))
def test_pose_error_at_half_to_one_and_a_half_metres_is_bounded(condition, calibration, registry):
    noise, blur = (0.0, 0.0) if condition == "clean" else (3.0, 1.0)
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, noise_std=noise, blur_sigma=blur,
                             seed=4)
    errors = pose_errors(TagDetector(registry.tag_size), camera, (0.5, 1.5), 20, seed=3)
    median_mm, relative, p90, worst = POSE_BOUNDS[condition]
    assert np.median(errors.position) * 1000 < median_mm
    assert errors.relative.max() < relative
    assert np.percentile(errors.rotation_deg, 90) < p90
    assert errors.rotation_deg.max() < worst


def _summaries(calibration, registry, refinements: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Pose error summaries of each corner refinement on the same 20 clean frames."""
    intrinsics = camera_intrinsics(calibration)
    measured = {}
    for refinement in refinements:
        camera = SyntheticCamera(intrinsics, registry.tag_size, noise_std=0.0, blur_sigma=0.0, seed=4)
        measured[refinement] = pose_errors(TagDetector(registry.tag_size, refinement=refinement), camera,
                                           (0.5, 1.5), 20, seed=3).summary()
    return measured


@pytest.mark.parametrize("better,worse", [("edges", "apriltag"), ("apriltag", "subpix")])
def test_each_refinement_step_beats_the_one_before_on_the_same_frames(better, worse, calibration, registry):
    measured = _summaries(calibration, registry, (better, worse))
    for key in ("tag_position_error_mm_median", "tag_rotation_error_deg_p90"):
        assert measured[better][key] < 0.7 * measured[worse][key], measured


def test_corners_are_in_opencvs_pixel_convention(calibration, registry):
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, noise_std=0.0, blur_sigma=0.0)
    detector = TagDetector(registry.tag_size)
    offsets = []
    for yaw in np.linspace(-3.0, 3.0, 12):
        placement = TagPlacement(5, rot_z(yaw) @ np.diag([1.0, -1.0, -1.0]), np.array([0.01, -0.02, 0.7]))
        camera.scene = [placement]
        (found,) = detector.detect(camera.read())
        offsets.append(found.corners - camera._project(detector.object_points, placement))
    bias = np.mean(np.concatenate(offsets), axis=0)
    assert np.all(np.abs(bias) < CORNER_BIAS_BOUND_PX), bias


@pytest.mark.parametrize("seed", BENCH_SEEDS)
def test_bench_tag_accuracy_meets_the_target_on_every_seed(seed):
    summary = bench_tag_accuracy(seed)
    assert summary["tag_position_error_mm_median"] <= 1.0
    assert summary["tag_rotation_error_deg_p90"] <= 0.5


def test_no_tag_gives_an_empty_list(calibration, registry):
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size)
    assert TagDetector(registry.tag_size).detect(camera.read()) == []


def test_registry_matches_the_real_preset(registry, real):
    registry.check_scenario(real)
    assert len(registry.boxes) == 9
    assert registry.box(4) == Box((12, 6, 8), 1500, 3)


def test_bundled_holdout_cartons_registry_names_that_catalogue_box_for_box():
    """The hold-out cartons are built on the real-cell dry run with their own tags (`--tags`)."""
    from pallet_suite.resources import ASSETS_DIR
    from pallet_suite.scenario import load_scenario

    registry = load_registry(ASSETS_DIR / "tags" / "holdout_cartons.yaml")
    registry.check_scenario(load_scenario(preset="holdout_cartons"))
    with pytest.raises(TagError, match="does not match"):
        registry.check_scenario(load_scenario(preset="real"))


def test_registry_that_differs_from_the_scenario_is_refused(registry, real):
    boxes = dict(registry.boxes)
    boxes[8] = Box((12, 12, 5), 150, 0.6)
    with pytest.raises(TagError, match="does not match scenario 'real'"):
        TagRegistry(boxes, registry.tag_size, "inch", "edited").check_scenario(real)


def test_bad_registry_file_is_refused(tmp_path):
    path = tmp_path / "reg.yaml"
    path.write_text("tag_size_m: 0.1\ntags: {3: {size: [1, 2], density: 1, rigidity: 1}}\n")
    with pytest.raises(TagError, match="tag 3"):
        load_registry(path)


@pytest.fixture
def buffer_view(calibration, registry):
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, seed=2)
    conveyor = SimulatedConveyor(calibration, camera, 0.0254, np.random.default_rng(1))
    return camera, conveyor, TagDetector(registry.tag_size)


def test_buffer_is_built_from_the_tag_seen(buffer_view, registry, calibration):
    camera, conveyor, detector = buffer_view
    for tag_id in (0, 4, 8):
        conveyor.present([(tag_id, registry.box(tag_id))])
        (seen,) = read_buffer(detector.detect(camera.read()), registry, calibration, 0.0254)
        position, yaw = conveyor.truth[tag_id]
        assert seen.tag_id == tag_id and seen.box == registry.box(tag_id) and seen.slot == 0
        assert np.linalg.norm(seen.pick.position - position) < PICK_POSITION_BOUND_M
        assert abs(seen.pick.yaw - yaw) < math.radians(PICK_YAW_BOUND_DEG)


def test_unknown_tag_is_refused(buffer_view, registry, calibration):
    camera, conveyor, detector = buffer_view
    conveyor.present([(23, registry.box(0))])
    with pytest.raises(TagError, match="tag 23 is not in the registry.*refusing to guess"):
        read_buffer(detector.detect(camera.read()), registry, calibration, 0.0254)


def test_duplicate_and_crowded_tags_are_ambiguous(buffer_view, registry, calibration):
    camera, conveyor, detector = buffer_view
    conveyor.present([(2, registry.box(2))])
    (placement,) = camera.scene
    shifted = TagPlacement(2, placement.rotation, placement.translation + [0.12, 0.0, 0.0])
    camera.scene = [placement, shifted]
    with pytest.raises(TagError, match="tag 2 seen 2 times"):
        read_buffer(detector.detect(camera.read()), registry, calibration, 0.0254)
    camera.scene = [placement, TagPlacement(6, placement.rotation, placement.translation + [0.16, 0.0, 0.0])]
    wide_slot = dataclasses.replace(calibration, slot_radius=0.3)
    with pytest.raises(TagError, match=r"tags [26] and [26] both on buffer slot 0"):
        read_buffer(detector.detect(camera.read()), registry, wide_slot, 0.0254)


def test_tag_on_a_box_of_the_wrong_height_is_refused(buffer_view, registry, calibration):
    camera, conveyor, detector = buffer_view
    conveyor.present([(8, registry.box(0))])  # tag 8 names a 4-inch box; this one is 8 inches tall
    with pytest.raises(TagError, match="wrong tag"):
        read_buffer(detector.detect(camera.read()), registry, calibration, 0.0254)
