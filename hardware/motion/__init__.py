"""Motion from plans: cell calibration, the arm's MuJoCo model, IK and pick/place joint waypoints."""
