"""No catalog that passes scenario validation makes a planner fail (issue 22): random valid catalogs (sizes
within the pallet, densities and rigidities anywhere in the schema's ranges, log-uniform) each get one short
episode of every planner, the bundled learned ones included where their grid, buffer and orientations serve it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pallet_suite.boxes import DENSITY, RIGIDITY
from pallet_suite.planners.registry import make_planner, planner_names
from pallet_suite.planners.rollout import run_episode
from pallet_suite.resources import asset
from pallet_suite.scenario import Scenario, load_scenario, parse_scenario

MAX_STEPS = 4  # placements per episode: enough to stack on what the planner placed first


def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(round(math.exp(rng.uniform(math.log(low), math.log(high))), 3))


def random_catalog(seed: int, paper_pallet: bool = False) -> Scenario:
    """A valid scenario on a small random pallet (so episodes are short), or on the paper's 25 x 25 x 20 one
    with its buffer of 5, with 1-4 random box types; odd seeds take the real cell's buffer 1 and rotation about z, so both bundled
    planners serve some of them."""
    rng = np.random.default_rng(seed)
    length, width, height = (int(rng.integers(8, 17)), int(rng.integers(8, 17)), int(rng.integers(6, 13)))
    if paper_pallet:
        length, width, height = load_scenario("paper").grid_shape
    z_only = seed % 2 == 1
    boxes = []
    for _ in range(int(rng.integers(1, 5))):
        size = [int(rng.integers(1, length + 1)), int(rng.integers(1, width + 1)), int(rng.integers(1, height + 1))]
        boxes.append({"size": size, "density": log_uniform(rng, DENSITY.low, DENSITY.high),
                      "rigidity": log_uniform(rng, RIGIDITY.low, RIGIDITY.high), "count": int(rng.integers(1, 4))})
    data = {**load_scenario("quick").to_dict(), "name": f"random_{seed}", "boxes": boxes,
            "pallet": {"length": length, "width": width, "max_height": height, "resolution": 1},
            "buffer_size": 1 if z_only else 5 if paper_pallet else int(rng.integers(1, 4)),
            "orientations": "z_only" if z_only else "all"}
    return parse_scenario(data, f"random catalog {seed}")


def learned_planners(scenario: Scenario) -> list[tuple[str, object]]:
    """(name, planner) of the bundled learned planners that serve `scenario`."""
    from pallet_suite.errors import CheckpointError
    from pallet_suite.train.planner import PolicyPlanner

    found = []
    for name in ("general", "paper", "real"):
        try:
            found.append((name, PolicyPlanner.load(asset("checkpoints", name), scenario=scenario)))
        except CheckpointError as exc:
            assert "serves" in str(exc) and "pallet train --scenario" in str(exc)
    return found


@pytest.mark.parametrize("seed, paper_pallet", [(0, False), (1, False), (2, False), (3, False), (4, True)])
def test_every_planner_plays_a_random_valid_catalog(seed, paper_pallet):
    scenario = random_catalog(seed, paper_pallet)
    total = len(scenario.boxes)
    for name in planner_names():
        stats = run_episode(scenario, make_planner(name, scenario, seed=seed), seed, max_steps=MAX_STEPS)
        assert 0 <= stats.placed <= min(total, MAX_STEPS), name
        assert 0.0 <= stats.utilization <= 1.0, name
    learned = learned_planners(scenario)
    assert {"general", "paper"} <= {name for name, _ in learned}  # their range covers every one of these pallets
    for name, planner in learned:
        stats = run_episode(scenario, planner, seed, mask="learned", mask_checkpoint=planner.folder,
                            max_steps=MAX_STEPS)
        assert 0 <= stats.placed <= min(total, MAX_STEPS), name


def test_the_random_catalogs_cover_both_bundled_planners_and_the_schema_ranges():
    """The test above reaches what it claims: the real planner serves some catalogs, and the box properties
    span the schema's ranges by orders of magnitude."""
    scenarios = [random_catalog(seed) for seed in range(4)]
    assert any(s.buffer_size == 1 and s.orientations == (0, 1) for s in scenarios)
    densities = [b.density for s in scenarios for b in s.box_types]
    rigidities = [b.rigidity for s in scenarios for b in s.box_types]
    assert max(densities) / min(densities) > 100 and max(rigidities) / min(rigidities) > 100
