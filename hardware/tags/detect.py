"""AprilTag 36h11 detection with `cv2.aruco.ArucoDetector` (subpixel corners) and pose by `solvePnP` (IPPE_SQUARE)."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hardware.camera.base import Frame
from hardware.camera.synthetic import tag_corners


@dataclass(frozen=True)
class Detection:
    """One tag: id, image corners (4 x 2, ArUco order), pose in the camera frame and reprojection error (px)."""

    tag_id: int
    corners: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    reprojection_error: float


class TagDetector:
    """Finds AprilTags of side `tag_size` (m) in frames and solves each one's pose."""

    def __init__(self, tag_size: float, dictionary: int = cv2.aruco.DICT_APRILTAG_36h11, subpixel: bool = True) -> None:
        self.tag_size = tag_size
        params = cv2.aruco.DetectorParameters()
        if subpixel:
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
            params.cornerRefinementWinSize = 3
            params.cornerRefinementMaxIterations = 50
            params.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary), params)
        self.object_points = tag_corners(tag_size)

    def detect(self, frame: Frame) -> list[Detection]:
        """All tags in the frame with their poses (an empty list when there is none)."""
        gray = cv2.cvtColor(frame.color, cv2.COLOR_BGR2GRAY) if frame.color.ndim == 3 else frame.color
        corners, ids, _ = self.detector.detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return []
        matrix, coefficients = frame.intrinsics.matrix, frame.intrinsics.coefficients
        detections = []
        for tag_corners_px, tag_id in zip(corners, ids.reshape(-1)):
            image_points = tag_corners_px.reshape(4, 2).astype(np.float64)
            ok, rvec, tvec = cv2.solvePnP(self.object_points, image_points, matrix, coefficients,
                                          flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if not ok:
                continue
            projected, _ = cv2.projectPoints(self.object_points, rvec, tvec, matrix, coefficients)
            error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - image_points) ** 2, axis=1))))
            detections.append(Detection(int(tag_id), image_points, cv2.Rodrigues(rvec)[0], tvec.reshape(3), error))
        return detections
