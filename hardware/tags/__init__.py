"""AprilTag reading: detection and pose with OpenCV's aruco module, the tag registry, the buffer from tags."""
