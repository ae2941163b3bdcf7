"""Frame sources: colour frames with intrinsics (and optional depth) from a RealSense, OpenCV or a synthetic renderer."""
