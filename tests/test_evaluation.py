import numpy as np
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.evaluation import TABLE_KEYS, evaluate, mean_interval, summarize, wilson_interval
from pallet_suite.planners.registry import make_planner
from pallet_suite.planners.rollout import EpisodeStats
from pallet_suite.scenario import load_scenario


def episode(utilization, reason, length=10):
    return EpisodeStats(seed=0, reward=utilization, length=length, utilization=utilization, placed=length,
                        end_reason=reason, truncated=False)


def test_summary_has_the_table_keys_and_intervals():
    stats = [episode(0.6, "success"), episode(0.2, "unstable", 4), episode(0.4, "infeasible", 6),
             episode(0.6, "success")]
    out = summarize(stats)
    assert [k for k in out if not k.endswith("_ci95")] == list(TABLE_KEYS)
    assert out["success_rate"] == 0.5 and out["unstable_rate"] == 0.25 and out["infeasible_rate"] == 0.25
    assert out["space_utilization"] == pytest.approx(0.45) and out["mean_episode_length"] == 7.5
    assert out["episodes"] == 4 and "episodes_ci95" not in out
    low, high = out["space_utilization_ci95"]
    assert low < 0.45 < high


def test_intervals_shrink_with_more_samples():
    assert wilson_interval(50, 100)[1] - wilson_interval(50, 100)[0] < wilson_interval(5, 10)[1] - wilson_interval(5, 10)[0]
    assert wilson_interval(0, 10)[0] == pytest.approx(0.0, abs=1e-12)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert mean_interval(np.array([1.0, 1.0, 1.0])) == [1.0, 1.0]


def test_no_episodes_is_an_error():
    with pytest.raises(PalletError):
        summarize([])


def test_parallel_results_equal_serial_ones():
    scenario = load_scenario(preset="quick")
    planner = make_planner("dbl", scenario)
    serial, serial_stats = evaluate(scenario, planner, 4, seed=3, workers=1, progress=False)
    parallel, parallel_stats = evaluate(scenario, planner, 4, seed=3, workers=2, progress=False)
    assert serial == parallel
    assert [s.as_dict() for s in serial_stats] == [s.as_dict() for s in parallel_stats]
    assert [s.seed for s in serial_stats] == [3, 4, 5, 6]
