"""The arm executor's failure reports: an arm link that touches the pile is a collision, named, in every phase."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the task lazily)
from pallet_suite.planners.base import Placement
from pallet_suite.scenario import load_scenario, parse_scenario

robosuite = pytest.importorskip("robosuite")

CARTON = {"size": [12, 12, 8], "density": 400, "rigidity": 3, "count": 1}


def _beside_a_pillar(height: float):
    """An env whose pallet holds one rigid 12 x 12 x `height` in pillar at cell (0, 0), teleported
    there, and a 12 x 12 x 8 carton waiting on the buffer; the carton's slot."""
    data = load_scenario(preset="real").to_dict()
    pillar = {"size": [12, 12, height], "density": 300, "rigidity": 3, "count": 1}
    data.update(name="pillar", buffer_size=2, boxes=[pillar, CARTON])
    env = robosuite.make("Palletize", robots="UR5e", scenario=parse_scenario(data).to_dict(), seed=0)
    env.reset()
    slot = next(i for i, box in enumerate(env.buffer) if box is not None and box.size[2] == height)
    placed = env.set_target(Placement(slot, 0, (0, 0)))
    env.set_box_pose(env.target_body, env.pallet_to_world(env.target_pose[:3]))
    mujoco.mj_forward(env.sim.model._model, env.sim.data._data)
    pillar_body = env.target_body
    env.commit_placement(placed, pillar_body)
    return env, pillar_body, next(i for i, box in enumerate(env.buffer) if box is not None)


@pytest.mark.parametrize("height", [12, 14])
def test_lowering_beside_a_tall_stack(height):
    """Lowering the carton to the floor cell (0, 12): beside a 12 in pillar the arm clears it; beside
    a 14 in pillar the UR5e's forearm meets the pillar's lid, and the executor stops there and says
    so, where it used to push on and report success."""
    from pallet_suite.arm.executor import ArmExecutor

    env, pillar, slot = _beside_a_pillar(height)
    start = env.box_pose(pillar)[:3].copy()
    result = ArmExecutor(env).execute(Placement(slot, 0, (0, 12)))
    if height == 12:
        assert result.ok and result.failure is None and result.detail is None
    else:
        assert (result.ok, result.failure, result.phase) == (False, "collision", "lower")
        assert result.detail.startswith("robot0_forearm_link touched ") and result.detail.endswith("_lid")
        assert result.as_dict()["detail"] == result.detail
    assert np.linalg.norm(env.box_pose(pillar)[:3] - start) < 0.005  # the pillar was not shoved aside
