"""PalletEnv with `catalog_draw`: a catalog of its own per episode, seeded by the env; fixed catalogs as before."""
import numpy as np
import pytest

from pallet_suite.boxes import BoxSequence
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.errors import PalletError
from pallet_suite.placement.loop import play_episode
from pallet_suite.placement.teleport import TeleportTarget
from pallet_suite.planners.registry import make_planner
from pallet_suite.planners.rollout import run_episode
from pallet_suite.scenario import load_scenario


@pytest.fixture(scope="module")
def general():
    return load_scenario(preset="general")


def _queue(env: PalletEnv) -> list:
    return list(env.sequence._queue)


def test_each_seed_draws_its_own_catalog(general):
    env = PalletEnv(preset="general")
    catalogs = {}
    for seed in (0, 1, 2, 3):
        env.reset(seed=seed)
        catalogs[seed] = env.episode_scenario.catalog
        assert env.episode_scenario.catalog_draw is None and env.scenario is not env.episode_scenario
        assert env.episode_scenario.catalog == general.catalog_draw.draw(np.random.default_rng(seed))
        assert env.state.scenario is env.episode_scenario
        assert env.max_steps == 2 * len(env.episode_scenario.boxes)
    assert len(set(catalogs.values())) == 4
    assert env.scenario.catalog == general.catalog  # the reference catalog stays the env's scenario's


def test_the_same_seed_gives_the_same_episode():
    first, second = PalletEnv(preset="general"), PalletEnv(preset="general")
    obs_a, _ = first.reset(seed=11)
    obs_b, _ = second.reset(seed=11)
    assert first.episode_scenario.catalog == second.episode_scenario.catalog
    assert _queue(first) == _queue(second) and first.sequence.buffer == second.sequence.buffer
    assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    first.reset(seed=11)  # a reseed on the same env replays it
    assert first.episode_scenario.catalog == second.episode_scenario.catalog and _queue(first) == _queue(second)


def test_the_constructor_seed_fixes_the_first_catalog_and_later_episodes_draw_anew():
    env, twin = PalletEnv(preset="general", seed=4), PalletEnv(preset="general")
    env.reset()
    twin.reset(seed=4)
    assert env.episode_scenario.catalog == twin.episode_scenario.catalog
    seen = {env.episode_scenario.catalog}
    for _ in range(3):
        env.reset()
        seen.add(env.episode_scenario.catalog)
    assert len(seen) == 4


def test_the_sequence_follows_the_catalog_drawn_from_the_same_generator(general):
    env = PalletEnv(preset="general")
    env.reset(seed=7)
    rng = np.random.default_rng(7)  # gymnasium seeds np_random as default_rng(seed)
    catalog = general.drawn(rng)
    expected = BoxSequence(catalog.boxes, general.buffer_size, rng)
    assert _queue(env) == list(expected._queue) and env.sequence.buffer == expected.buffer


def test_explicit_max_steps_is_kept_across_catalogs():
    env = PalletEnv(preset="general", max_steps=7)
    for seed in range(3):
        env.reset(seed=seed)
        assert env.max_steps == 7
    with pytest.raises(PalletError, match="max_steps"):
        PalletEnv(preset="general", max_steps=0)


@pytest.mark.parametrize("seed", [0, 3, 12345])
def test_the_paper_sequence_is_unchanged(paper, seed):
    """Without catalog_draw the reset draws nothing more: the arrival order is BoxSequence's on np_random alone."""
    env = PalletEnv(preset="paper")
    env.reset(seed=seed)
    assert env.episode_scenario is env.scenario
    rng = np.random.default_rng(seed)
    expected = BoxSequence(paper.boxes, paper.buffer_size, rng)
    assert _queue(env) == list(expected._queue) and env.sequence.buffer == expected.buffer
    assert env.np_random.bit_generator.state == rng.bit_generator.state  # nothing else consumed
    assert env.max_steps == 2 * len(paper.boxes) == 80
    rebuilt = PalletEnv(scenario=paper.to_dict())
    rebuilt.reset(seed=seed)
    assert _queue(rebuilt) == _queue(env) and rebuilt.sequence.buffer == env.sequence.buffer


def test_a_known_paper_order(paper):
    """The first buffer of paper on seed 0, as permutation(40) on default_rng(0) gives it (a pinned figure)."""
    env = PalletEnv(preset="paper")
    env.reset(seed=0)
    order = np.random.default_rng(0).permutation(40)
    assert [b for b in env.sequence.buffer] == [paper.boxes[i] for i in order[:5]]


@pytest.mark.parametrize("seed", [0, 1])
def test_greedy_episodes_on_general_end_and_count_the_drawn_boxes(general, seed):
    env = PalletEnv(preset="general", mask="heuristic")
    planner = make_planner("greedy", general, seed=seed)
    stats = run_episode(env, planner, seed)
    drawn = len(env.episode_scenario.boxes)
    assert env.episode_scenario.catalog == general.catalog_draw.draw(np.random.default_rng(seed))
    assert 1 <= stats.placed <= drawn and 1 <= stats.length <= 2 * drawn
    assert stats.end_reason in ("success", "infeasible", "unstable") or stats.truncated
    assert 0.0 < stats.utilization <= 1.0
    if stats.end_reason == "success":
        assert stats.placed == drawn
    placed = env.state.placed
    assert len(placed) == stats.placed
    assert {p.box for p in placed} <= {box for box, _ in env.episode_scenario.catalog}  # the drawn boxes went down
    assert stats.utilization == pytest.approx(sum(p.box.volume for p in placed) / general.pallet_volume)


def test_the_episode_reports_the_drawn_box_count(general):
    env = PalletEnv(preset="general", mask="heuristic")
    target = TeleportTarget(env)
    episode = play_episode(target, make_planner("greedy", general, seed=2), seed=2)
    drawn = len(env.episode_scenario.boxes)
    assert episode.boxes_total == drawn == sum(count for _, count in env.episode_scenario.catalog)
    assert drawn != len(general.boxes) or env.episode_scenario.catalog != general.catalog
    assert episode.placed <= drawn


def test_the_robosuite_env_refuses_a_drawn_catalog():
    pytest.importorskip("robosuite")
    from pallet_suite.arm.environments.palletize import Palletize

    with pytest.raises(PalletError, match="catalog_draw"):
        Palletize(preset="general")
