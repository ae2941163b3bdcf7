"""Frames from OpenCV's VideoCapture: a video file, a device index, or an image pattern (`frame_%04d.png`).

VideoCapture knows no intrinsics, so they come from the cell calibration (or any `Intrinsics`);
frames of another size than the calibration are refused rather than silently mis-measured.
"""
from __future__ import annotations

import time

import cv2

from pallet_suite.hardware.camera.base import Frame, FrameSource, Intrinsics
from pallet_suite.hardware.errors import CameraError


class VideoCaptureSource(FrameSource):
    """Reads `source` (path, pattern, or device index as a digit string) with intrinsics `intrinsics`."""

    def __init__(self, source: str, intrinsics: Intrinsics) -> None:
        self.source = source
        self.intrinsics = intrinsics
        self.capture = cv2.VideoCapture(int(source) if source.isdigit() else source)
        if not self.capture.isOpened():
            raise CameraError(f"cannot open video source '{source}' (file, image pattern or device index)")

    def read(self) -> Frame:
        ok, image = self.capture.read()
        if not ok or image is None:
            raise CameraError(f"no more frames from '{self.source}'")
        if image.shape[1] != self.intrinsics.width or image.shape[0] != self.intrinsics.height:
            raise CameraError(f"frame from '{self.source}' is {image.shape[1]}x{image.shape[0]} but the intrinsics "
                              f"are for {self.intrinsics.width}x{self.intrinsics.height}")
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        return Frame(image, self.intrinsics, timestamp=time.time())

    def close(self) -> None:
        self.capture.release()
