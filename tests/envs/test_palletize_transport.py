"""With `transport: {k}` in the scenario an episode that places every box succeeds only if the finished pile
passes the transport test at k, in the env and in the placement loop; without the key nothing changes."""
from __future__ import annotations

import pytest

from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.evaluation import common_keys
from pallet_suite.placement.loop import play_episode, summarize_episodes
from pallet_suite.placement.teleport import TeleportTarget
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.planners.rollout import run_episode
from pallet_suite.scenario import parse_scenario
from tests.physics.test_transport import LIGHT, cases_scenario

COLUMN = [(9, 9)] * 4                           # 24 in of light boxes: tips at about 0.25 g
LAYER = [(6, 6), (12, 6), (6, 12), (12, 12)]    # the same boxes side by side: slide only at mu = 0.5


def four_light_boxes(k: float | None):
    data = cases_scenario().to_dict()
    data.update(boxes=[{**LIGHT.to_dict(), "count": 4}], buffer_size=1)
    if k is not None:
        data["transport"] = {"k": k}
    return parse_scenario(data)


class Cells(Planner):
    """Puts the next box (slot 0, orientation 0) at the next of `cells`."""

    name = "cells"

    def __init__(self, cells: list[tuple[int, int]]) -> None:
        self.cells = cells

    def reset(self, seed: int | None = None) -> None:
        self.left = list(self.cells)

    def plan(self, state: PlanningState) -> Placement:
        return Placement(0, 0, self.left.pop(0))


def run_env(k: float | None, cells: list[tuple[int, int]]) -> dict:
    """The last step's info, with the episode's return and the pallet's utilisation added."""
    env = PalletEnv(scenario=four_light_boxes(k), mask="heuristic")
    env.reset(seed=0)
    total = 0.0
    for cell in cells:
        _, reward, terminated, _, info = env.step((0, 0, *cell))
        total += reward
    assert terminated and info["placed"] == 4 and info["used_cell"] == cell
    return {**info, "return": total, "utilization": env.state.utilization}


def test_the_env_ends_a_full_pallet_that_fails_transport_as_transport_unsafe() -> None:
    column = run_env(0.5, COLUMN)
    assert column["end_reason"] == "transport_unsafe" and not column["transport"]["passed"]
    last_box = LIGHT.volume / four_light_boxes(0.5).pallet_volume
    assert column["return"] == pytest.approx(column["utilization"] - last_box)  # the last box earns nothing
    layer = run_env(0.5, LAYER)
    assert layer["end_reason"] == "success" and layer["transport"]["passed"]
    plain = run_env(None, COLUMN)
    assert plain["end_reason"] == "success" and "transport" not in plain
    assert layer["return"] == pytest.approx(layer["utilization"]) == plain["return"]


@pytest.mark.parametrize("k, end", [(0.5, "transport_unsafe"), (0.2, "success"), (None, "success")])
def test_the_loop_counts_a_full_pallet_a_success_only_if_it_passes(k: float | None, end: str) -> None:
    target = TeleportTarget(PalletEnv(scenario=four_light_boxes(k), mask="heuristic"))
    episode = play_episode(target, Cells(COLUMN), seed=0)
    assert episode.placed == 4 and episode.end_reason == end
    summary = summarize_episodes("teleport", [episode])
    assert summary["complete"] == (end == "success") and summary["end_reasons"] == {end: 1}
    if k is None:
        assert episode.transport is None and summary["transport_safe_complete"] is None
    else:
        assert summary["transport_safe_complete"] == summary["success_rate"]
    assert all(step.placed for step in episode.steps)  # an unsafe pile's last box is down too
    assert common_keys([run_episode(four_light_boxes(k), Cells(COLUMN), seed=0)])["end_reasons"] == {end: 1}
    if end == "transport_unsafe":
        assert "fails the transport test at 0.5 g" in episode.stop_detail
