"""The fast window arithmetic of the per-cell terms against its definition, cell by cell."""
import numpy as np
import pytest

from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.planners.features import BoxScales, Footprint, StepContext, cell_terms, window_min, window_sum


@pytest.fixture(scope="module")
def states(paper):
    return [q.state for q in mid_episode_queries(paper, 4, seed=11)]


@pytest.mark.parametrize("size", [(1, 1), (4, 6), (6, 4), (25, 25)])
def test_window_sum_and_min_are_the_sums_and_minima_of_each_window(size):
    values = np.random.default_rng(0).integers(0, 20, (25, 25))
    lx, ly = size
    expected_sum = [[values[i:i + lx, j:j + ly].sum() for j in range(26 - ly)] for i in range(26 - lx)]
    expected_min = [[values[i:i + lx, j:j + ly].min() for j in range(26 - ly)] for i in range(26 - lx)]
    assert np.array_equal(window_sum(values, size), expected_sum)
    assert np.array_equal(window_min(values, size), expected_min)


@pytest.mark.parametrize("extent", [(4, 6, 6), (6, 6, 4), (8, 6, 6)])
def test_drop_map_and_support_terms_match_their_definition(paper, states, extent):
    lx, ly, lz = extent
    context = StepContext.of(states[0], BoxScales.of(paper.box_types))
    for pallet in states:
        heights = pallet.heightmap
        drop = pallet.drop_map(extent)
        terms = cell_terms(pallet, extent, drop, context)
        footprint = Footprint.of(pallet, extent, drop)
        for x, y in np.random.default_rng(1).integers(0, 26 - max(lx, ly), (30, 2)):
            under = heights[x:x + lx, y:y + ly]
            touching = under == under.max()
            assert drop[x, y] == under.max()
            assert footprint.count[x, y] == touching.sum()
            if under.max() > 0:
                assert terms["support"][x, y] == touching.sum() / (lx * ly)
            assert terms["gap"][x, y] == pytest.approx((under.max() - under).sum() / (lx * ly * lz))
        assert (drop[26 - lx:, :] == -1).all() and (drop[:, 26 - ly:] == -1).all()


def test_touched_sum_adds_only_the_columns_meeting_the_bottom(states):
    pallet = states[-1]
    extent = (6, 6, 4)
    footprint = Footprint.of(pallet, extent, pallet.drop_map(extent))
    values = np.random.default_rng(2).random((1, 25, 25))
    got = footprint.touched_sum(values)[0]
    for x, y in [(0, 0), (5, 7), (19, 19), (10, 3)]:
        under = pallet.heightmap[x:x + 6, y:y + 6]
        assert got[x, y] == pytest.approx(values[0, x:x + 6, y:y + 6][under == under.max()].sum())


def test_a_box_listed_twice_counts_as_often_as_listed(paper, states):
    """Splitting a catalog entry in two changes nothing a planner reads about the boxes still to come."""
    from pallet_suite.scenario import parse_scenario

    data = paper.to_dict()
    soft4, soft6, hard6, hard8 = data["boxes"]
    split = parse_scenario({**data, "boxes": [soft4, soft6, {**hard6, "count": 4}, {**hard6, "count": 6}, hard8]})
    pallet = states[1]
    twin = pallet.copy()
    twin.scenario = split
    scales = BoxScales.of(paper.box_types)
    assert StepContext.of(twin, scales) == StepContext.of(pallet, scales)
    assert 0 < StepContext.of(pallet, scales).hard_left < 1
    assert BoxScales.of(split.box_types) == scales
