"""pallet_suite: physics-aware robotic palletization (Zhang et al.), teleport training and arm deployment.

Importing the package registers the gymnasium env `pallet_suite/Palletize-v0` and, when robosuite
is installed, the robosuite task `Palletize`.
"""
import os

# Headless by default: MuJoCo and robosuite pick their GL backend at import time.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

__version__ = "0.1.0"

if "pallet_suite/Palletize-v0" not in gymnasium.registry:
    gymnasium.register(id="pallet_suite/Palletize-v0", entry_point="pallet_suite.envs.palletize:PalletEnv")

from pallet_suite.arm.registration import register_robosuite_task  # noqa: E402

register_robosuite_task()
