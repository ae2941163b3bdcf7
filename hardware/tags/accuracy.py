"""Tag pose accuracy on synthetic frames: random poses of one tag drawn, detected, and compared with the truth.

Shared by the tests (bounds on it) and `pallet bench hardware` (the figures it reports), so both
measure the same thing: a tag turned freely about its normal and tilted up to 0.5 rad, facing
the camera, near the optical axis, at a depth drawn from `depths`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pallet_suite.hardware.camera.synthetic import SyntheticCamera, TagPlacement
from pallet_suite.hardware.motion.calibration import rot_z
from pallet_suite.hardware.tags.detect import TagDetector

MAX_TILT_RAD = 0.5
FACING_CAMERA = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class PoseErrors:
    """Per-frame position error (m), relative position error (of the depth) and rotation error (deg)."""

    position: np.ndarray
    relative: np.ndarray
    rotation_deg: np.ndarray

    def summary(self) -> dict[str, float]:
        return {"tag_position_error_mm_median": float(np.median(self.position) * 1000.0),
                "tag_rotation_error_deg_p90": float(np.percentile(self.rotation_deg, 90))}


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1))))


def pose_errors(detector: TagDetector, camera: SyntheticCamera, depths: tuple[float, float], frames: int,
                seed: int) -> PoseErrors:
    """Errors of `detector` over `frames` random poses; a frame where the tag is not found raises RuntimeError."""
    rng = np.random.default_rng(seed)
    position, relative, rotation = [], [], []
    for _ in range(frames):
        depth = rng.uniform(*depths)
        a = rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)
        tilt = rot_z(rng.uniform(-np.pi, np.pi)) @ np.array(
            [[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        truth = tilt @ FACING_CAMERA
        translation = np.array([rng.uniform(-0.1, 0.1) * depth, rng.uniform(-0.08, 0.08) * depth, depth])
        camera.scene = [TagPlacement(5, truth, translation, (0.3, 0.3))]
        found = detector.detect(camera.read())
        if [d.tag_id for d in found] != [5]:
            raise RuntimeError(f"tag not found once at depth {depth:.2f} m (got {[d.tag_id for d in found]})")
        error = float(np.linalg.norm(found[0].translation - translation))
        position.append(error)
        relative.append(error / depth)
        rotation.append(_angle_deg(found[0].rotation, truth))
    return PoseErrors(np.array(position), np.array(relative), np.array(rotation))
