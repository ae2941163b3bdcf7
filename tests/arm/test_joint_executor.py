"""The joint executor: the reach model's checked waypoints, followed on absolute joint control."""
from __future__ import annotations

import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the task lazily)
from pallet_suite.errors import PalletError
from pallet_suite.planners.base import Placement
from pallet_suite.scenario import load_scenario

robosuite = pytest.importorskip("robosuite")


def test_a_box_lands_on_its_planned_pose_within_the_thresholds():
    from pallet_suite.arm.deploy import make_env
    from pallet_suite.arm.joint_executor import JointPathExecutor

    scenario = load_scenario(preset="real")
    env = make_env(scenario, "UR5e", 0)
    env.reset()
    executor = JointPathExecutor(env)
    result = executor.execute(Placement(0, 0, (12, 0)))
    assert result.ok, result.as_dict()
    assert 50 < result.steps < 200  # a timed path, not servoing: ~100 control steps home to home
    error, limits = env.target_error(), scenario.thresholds
    assert error["drift"] <= limits.drift and error["tilt_deg"] <= limits.tilt_deg
    assert abs(error["dz"]) <= limits.sink and error["yaw_deg"] <= limits.tilt_deg
    assert env._check_success()
    home = executor.reach.motion.home
    assert np.abs(env.sim.data.qpos[executor.qpos_index] - home).max() < 0.02  # back home, ready for the next


@pytest.mark.parametrize("height", [12, 14])
def test_the_forearm_beside_a_tall_stack_is_refused_before_it_moves(beside_a_pillar, height):
    """The carton to the floor cell (0, 12) beside a pillar at (0, 0): beside 12 in the arm places it;
    beside 14 in the reach model sees the forearm meet the pillar on the way down, and nothing moves."""
    from pallet_suite.arm.joint_executor import JointPathExecutor

    env, pillar = beside_a_pillar(height, "JOINT")
    start, q = env.box_pose(pillar)[:3].copy(), env.sim.data.qpos[:6].copy()
    result = JointPathExecutor(env).execute(Placement(0, 0, (0, 12)))
    if height == 12:
        assert result.ok and result.failure is None, result.as_dict()
    else:
        assert (result.ok, result.failure, result.phase, result.steps) == (False, "unreachable", "place", 0)
        assert result.detail == "forearm_link would touch the box at cell (0, 0, 0) moving to 'place'"
        assert np.array_equal(env.sim.data.qpos[:6], q)
    assert np.linalg.norm(env.box_pose(pillar)[:3] - start) < 0.005  # the pillar was not touched


def test_an_osc_env_is_refused():
    from pallet_suite.arm.deploy import make_env
    from pallet_suite.arm.joint_executor import JointPathExecutor

    env = make_env(load_scenario(preset="real"), "UR5e", 0, controller="BASIC")
    with pytest.raises(PalletError, match="absolute JOINT_POSITION targets; the arm controller is OSC_POSE"):
        JointPathExecutor(env)


def test_seed_112_pile_near_the_base_stands_as_teleported():
    """Seed 112's first four placements (real preset, learned planner), one box at a time on the cell's
    buffer slot. The 17 kg carton to (12, 0) used to land 0.46 in off its cell (the weld-held box was
    outside the arm's dynamics, so the heavy carton swung the cup 13 deg off vertical and overshot the
    way down) and leaned into cell (0, 0); the fourth carton, lowered there beside it, caught its edge
    14 cm up, was let go and fell against the robot's pedestal (tilt 31 deg) where teleport saw it stand."""
    from pallet_suite.arm.deploy import make_env
    from pallet_suite.arm.joint_executor import JointPathExecutor
    from pallet_suite.arm.verdict import judge_arm, reference_poses
    from pallet_suite.physics.oracle import StabilityOracle
    from pallet_suite.scenario import parse_scenario

    boxes = [({"size": [12, 12, 6], "density": 150, "rigidity": 0.5}, (12, 12)),
             ({"size": [12, 12, 6], "density": 1200, "rigidity": 3}, (12, 0)),
             ({"size": [12, 12, 8], "density": 600, "rigidity": 2}, (0, 12)),
             ({"size": [12, 12, 8], "density": 400, "rigidity": 3}, (0, 0))]
    data = load_scenario(preset="real").to_dict()
    data.update(name="seed-112", buffer_size=1, boxes=[{**box, "count": 1} for box, _ in boxes])
    scenario = parse_scenario(data)
    env = make_env(scenario, "UR5e", 0, arrival_order=[0, 1, 2, 3])
    env.reset()
    executor, oracle = JointPathExecutor(env), StabilityOracle(scenario)
    for index, (_, cell) in enumerate(boxes):
        placed = env.pallet.candidate(env.buffer[0], 0, *cell)
        assert oracle.judge(env.pallet, placed).stable
        result = executor.execute(Placement(0, 0, cell))
        assert result.ok, (index, result.as_dict())
        verdict = judge_arm(env, placed, result.body, reference_poses(env, result.planned))
        assert verdict.stable and verdict.drift < 0.1 and verdict.tilt_deg < 1.0, (index, verdict.as_dict())
        env.commit_placement(placed, result.body)


def _arm_and_teleport(boxes: list[tuple[dict, tuple[int, int]]], name: str) -> list[tuple]:
    """Place `boxes` ((type, cell) in order, each delivered alone to the cell's buffer slot) with the joint
    executor; (teleport verdict, arm verdict) of each placement, judged on the arm's pile as the robosuite
    target judges them."""
    from pallet_suite.arm.deploy import make_env
    from pallet_suite.arm.joint_executor import JointPathExecutor
    from pallet_suite.arm.verdict import judge_arm, reference_poses
    from pallet_suite.physics.oracle import StabilityOracle
    from pallet_suite.scenario import parse_scenario

    data = load_scenario(preset="real").to_dict()
    data.update(name=name, buffer_size=1, boxes=[{**box, "count": 1} for box, _ in boxes])
    scenario = parse_scenario(data)
    env = make_env(scenario, "UR5e", 0, arrival_order=list(range(len(boxes))))
    env.reset()
    executor, oracle = JointPathExecutor(env), StabilityOracle(scenario)
    verdicts = []
    for index, (_, cell) in enumerate(boxes):
        placed = env.pallet.candidate(env.buffer[0], 0, *cell)
        teleport = oracle.judge(env.pallet, placed)
        result = executor.execute(Placement(0, 0, cell))
        assert result.ok, (index, result.as_dict())
        verdicts.append((teleport, judge_arm(env, placed, result.body, reference_poses(env, result.planned))))
        env.commit_placement(placed, result.body)
    return verdicts


HEAVY = {"size": [12, 12, 6], "density": 1200, "rigidity": 3}   # 17 kg


def test_seed_103_heavy_carton_on_a_soft_one_stands_as_teleported():
    """Seed 103's eighth placement (real preset, learned planner) on the boxes under and beside it: the
    17 kg carton to (12, 12) rests on the soft 12 x 8 carton at (12, 16), its centre of mass 2 in inside
    that support, its load (167 N) under the soft carton's crush capacity (303 N). It used to end `sink`
    1.19 in / tilt 7.6 deg under the arm where teleport judged it stable (sink 0.36 in): a load on a crush
    lid pushed against the lid's 74 g alone, so the carton sank 6 mm into the 6 mm lid at the support's
    edge, the collider lost that edge's contact and the carton fell through it onto the stack beside."""
    soft = {"size": [12, 8, 8], "density": 200, "rigidity": 0.7}
    base = {"size": [12, 12, 8], "density": 400, "rigidity": 3}
    soft6 = {"size": [12, 12, 6], "density": 150, "rigidity": 0.5}
    verdicts = _arm_and_teleport([(soft, (12, 16)), (base, (12, 0)), (soft6, (12, 0)), (HEAVY, (12, 12))],
                                 "seed-103")
    for index, (teleport, arm) in enumerate(verdicts):
        assert teleport.stable and arm.stable, (index, teleport.as_dict(), arm.as_dict())
    teleport, arm = verdicts[-1]
    assert arm.sink < 0.2 and arm.tilt_deg < 1.0 and abs(arm.sink - teleport.sink) < 0.05, arm.as_dict()


def test_a_carton_on_a_box_it_crushes_sinks_on_both_targets():
    """The same 17 kg carton on a box whose top bears 37 N (rigidity 0.2): both verdicts catch the crush, and
    under the arm (judged after the pile settles) the lid has given way by its whole travel (2 in)."""
    weak = {"size": [12, 12, 8], "density": 150, "rigidity": 0.2}
    (_, _), (teleport, arm) = _arm_and_teleport([(weak, (12, 12)), (HEAVY, (12, 12))], "crush")
    assert (teleport.stable, teleport.reason) == (arm.stable, arm.reason) == (False, "sink")
    assert arm.sink > 1.9, arm.as_dict()
