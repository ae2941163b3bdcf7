"""Execution noise: exact by default on the paper preset, a robot-like placement when switched on."""
import numpy as np
import pytest

from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle, commit
from pallet_suite.physics.world import limit_to_clearance, release_pose, side_clearance
from pallet_suite.scenario import load_scenario


def _floor_layer(scenario, seed: int, limit: bool = True, monkeypatch=None) -> bool:
    """Eight hard 8x6x6 boxes side by side on the floor, each under the scenario's execution noise."""
    hard = scenario.box_types[3]
    oracle, state, rng = StabilityOracle(scenario), PalletState(scenario), np.random.default_rng(seed)
    for i in range(8):
        placed = state.candidate(hard, 0, 8 * (i % 3), 6 * (i // 3))
        verdict = oracle.judge(state, placed, rng, scenario.execution_noise)
        if not verdict.stable:
            return False
        commit(state, placed, verdict)
    return True


def test_paper_and_quick_execute_exactly_real_has_a_cell_error():
    assert load_scenario(preset="paper").execution_noise.exact
    assert load_scenario(preset="quick").execution_noise.exact
    real = load_scenario(preset="real").execution_noise
    assert 0 < real.xy_std < 0.2 and 0 < real.yaw_std_deg <= 2
    on = load_scenario(preset="paper").with_execution_noise(True)
    assert on.execution_noise == on.noise  # switched on without a setting: the labelling noise
    assert load_scenario(preset="real").with_execution_noise(False).execution_noise.exact


def test_tight_floor_layer_holds_on_every_noise_seed():
    scenario = load_scenario(preset="paper").with_execution_noise(True)
    assert all(_floor_layer(scenario, seed) for seed in range(10))


def test_unlimited_yaw_would_push_neighbours_apart(monkeypatch):
    """The same layer teleported with the raw noise (no robot-like limit) fails on some seeds."""
    import pallet_suite.physics.world as world

    monkeypatch.setattr(world, "limit_to_clearance", lambda state, placed, dx, dy, yaw: (dx, dy, yaw))
    scenario = load_scenario(preset="paper").with_execution_noise(True)
    assert not all(_floor_layer(scenario, seed) for seed in range(10))


def test_clearance_limits_offset_and_yaw_in_a_slot():
    scenario = load_scenario(preset="paper")
    state = PalletState(scenario)
    hard = scenario.box_types[2]  # 6x6x6
    for x in (0, 12):
        placed = state.candidate(hard, 0, x, 0)
        state.add(placed, release_pose(state, placed))
    slot = state.candidate(hard, 0, 6, 0)  # between two boxes, against the pallet edge at y = 0
    left, right, front, back = side_clearance(state, slot)
    assert left == pytest.approx(0.001) and right == pytest.approx(0.001) and front == pytest.approx(0.001)
    assert back > 0.4
    dx, dy, yaw = limit_to_clearance(state, slot, 0.01, -0.01, np.deg2rad(5))
    assert dx <= right + 1e-12 and dy >= -front - 1e-12 and abs(yaw) < np.deg2rad(0.5)
    free = state.candidate(hard, 0, 18, 18)  # open space: the noise passes unchanged
    assert limit_to_clearance(state, free, 0.001, 0.001, np.deg2rad(5)) == pytest.approx((0.001, 0.001, np.deg2rad(5)))


def test_env_keyword_switches_execution_noise():
    assert PalletEnv(preset="paper").scenario.execution_noise.exact
    assert not PalletEnv(preset="paper", execution_noise=True).scenario.execution_noise.exact
    assert PalletEnv(preset="real", execution_noise=False).scenario.execution_noise.exact
