"""A simulated infeed: it puts each arriving box on a buffer slot (with placement noise) and shows its tag
to the synthetic camera, at the pose the camera calibration says it should appear."""
from __future__ import annotations

import math

import numpy as np

from pallet_suite.hardware.camera.synthetic import SyntheticCamera, TagPlacement
from pallet_suite.hardware.motion.calibration import Calibration, rot_z
from pallet_suite.boxes import Box


class SimulatedConveyor:
    """Places boxes on the calibrated buffer slots and keeps `camera.scene` in step."""

    def __init__(self, calibration: Calibration, camera: SyntheticCamera, metres_per_unit: float,
                 rng: np.random.Generator, xy_std: float = 0.005, yaw_std_deg: float = 3.0) -> None:
        self.calibration = calibration
        self.camera = camera
        self.metres_per_unit = metres_per_unit
        self.rng = rng
        self.xy_std = xy_std
        self.yaw_std = math.radians(yaw_std_deg)
        self.truth: dict[int, tuple[np.ndarray, float]] = {}

    def present(self, boxes: list[tuple[int, Box] | None]) -> None:
        """Show `(tag id, box)` on each slot (None: empty slot); truth keeps each tag's true top centre and yaw."""
        cam = self.calibration.camera
        scene, self.truth = [], {}
        for slot, entry in zip(self.calibration.buffer_slots, boxes):
            if entry is None:
                continue
            tag_id, box = entry
            yaw = slot.yaw + self.rng.normal(0.0, self.yaw_std)
            position = slot.origin + np.array([*self.rng.normal(0.0, self.xy_std, 2), box.size[2] * self.metres_per_unit])
            self.truth[tag_id] = (position, yaw)
            rotation = cam.rotation.T @ rot_z(yaw)
            translation = cam.rotation.T @ (position - cam.position)
            top = (box.size[0] * self.metres_per_unit, box.size[1] * self.metres_per_unit)
            scene.append(TagPlacement(tag_id, rotation, translation, top))
        self.camera.scene = scene
