"""AprilTag reading on synthetic frames: pose error under noise and blur, the registry, refusals, the buffer."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hardware.camera.synthetic import SyntheticCamera, TagPlacement
from hardware.deploy import camera_intrinsics
from hardware.errors import TagError
from hardware.motion.calibration import rot_z
from hardware.sim.conveyor import SimulatedConveyor
from hardware.tags.buffer import read_buffer
from hardware.tags.detect import TagDetector
from hardware.tags.registry import TagRegistry, load_registry
from pallet_suite.boxes import Box

# Stated bounds. Random poses: a 100 mm tag at 0.4-0.9 m, turned freely and tilted up to 29 deg,
# seen by the 640x480 camera (f = 615 px) with noise sigma 3 grey levels and Gaussian blur sigma
# 1 px. Position error at most 1.5 % of the distance, median under 4 mm (measured over three
# seeds: max 1.1 %, median 2.3-2.9 mm); rotation error: 90th percentile under 2.5 deg, max under
# 6 deg (measured: 1.0-2.1 deg and 3.9-5.6 deg; the worst are out-of-plane tilts of near-frontal
# tags, IPPE's weak direction). On the buffer (0.5 m, in-plane yaw) the pick pose is within 6 mm
# and 1 deg (measured: 4.1 mm, 0.2 deg).
POSITION_RELATIVE_BOUND = 0.015
POSITION_MEDIAN_BOUND_M = 0.004
ANGLE_P90_BOUND_DEG = 2.5
ANGLE_MAX_BOUND_DEG = 6.0
PICK_POSITION_BOUND_M = 0.006
PICK_YAW_BOUND_DEG = 1.0


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))


def test_pose_error_under_noise_and_blur_is_bounded(calibration, registry):
    rng = np.random.default_rng(3)
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, noise_std=3.0, blur_sigma=1.0, seed=4)
    detector = TagDetector(registry.tag_size)
    errors, relative, angles = [], [], []
    for _ in range(40):
        depth = rng.uniform(0.4, 0.9)
        tilt = rot_z(rng.uniform(-np.pi, np.pi)) @ np.array(
            [[1, 0, 0], [0, math.cos(a := rng.uniform(-0.5, 0.5)), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        rotation = tilt @ np.diag([1.0, -1.0, -1.0])  # facing the camera
        translation = np.array([rng.uniform(-0.1, 0.1) * depth, rng.uniform(-0.08, 0.08) * depth, depth])
        camera.scene = [TagPlacement(5, rotation, translation, (0.3, 0.3))]
        found = detector.detect(camera.read())
        assert [d.tag_id for d in found] == [5]
        errors.append(np.linalg.norm(found[0].translation - translation))
        relative.append(errors[-1] / depth)
        angles.append(_angle_deg(found[0].rotation, rotation))
    assert max(relative) < POSITION_RELATIVE_BOUND
    assert np.median(errors) < POSITION_MEDIAN_BOUND_M
    assert np.percentile(angles, 90) < ANGLE_P90_BOUND_DEG
    assert max(angles) < ANGLE_MAX_BOUND_DEG


def test_no_tag_gives_an_empty_list(calibration, registry):
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size)
    assert TagDetector(registry.tag_size).detect(camera.read()) == []


def test_registry_matches_the_real_preset(registry, real):
    registry.check_scenario(real)
    assert len(registry.boxes) == 9
    assert registry.box(4) == Box((12, 6, 8), 1500, 3)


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
