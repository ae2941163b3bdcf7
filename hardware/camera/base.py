"""The frame-source interface: every camera yields `Frame`s that carry their own intrinsics."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Iterator

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics (pixels) and OpenCV distortion coefficients (k1, k2, p1, p2, k3)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def coefficients(self) -> np.ndarray:
        return np.asarray(self.distortion, dtype=float)

    def scaled(self, width: int, height: int) -> "Intrinsics":
        """The same lens at another resolution (for benchmarks and resized streams)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, self.distortion)


@dataclass(frozen=True)
class Frame:
    """A BGR uint8 colour image, its intrinsics, optional depth (metres, same size) and a timestamp (s)."""

    color: np.ndarray
    intrinsics: Intrinsics
    depth: np.ndarray | None = None
    timestamp: float = 0.0


class FrameSource(ABC):
    """A camera: `read()` the next frame (CameraError when there is none); usable as a context manager."""

    @abstractmethod
    def read(self) -> Frame:
        """The next frame."""

    def close(self) -> None:
        """Release the device or file."""

    def __iter__(self) -> Iterator[Frame]:
        from pallet_suite.hardware.errors import CameraError

        while True:
            try:
                yield self.read()
            except CameraError:
                return

    def __enter__(self) -> "FrameSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
