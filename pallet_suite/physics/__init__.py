"""MuJoCo physics shared by the teleport oracle, the labeller and the robosuite task."""
