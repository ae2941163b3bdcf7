import numpy as np
import pytest

from pallet_suite.errors import PlacementError
from pallet_suite.pallet import PalletState
from tests.conftest import HARD6, HARD8, SOFT4, SOFT6


def test_drop_height_voxels_and_utilisation(paper):
    state = PalletState(paper)
    state.place(HARD6, 0, 0, 0)
    placed = state.place(SOFT4, 0, 3, 0)  # half over the hard box: rests at z = 6
    assert placed.cell == (3, 0, 6) and placed.extent == (6, 6, 4)
    assert state.heightmap[3:9, 0:6].max() == 10 and state.heightmap[0, 0] == 6
    assert state.voxels[0, 0, 0, 0] == 5000 and state.voxels[1, 4, 2, 7] == 0.5
    assert state.voxels[0, 8, 2, 2] == 0  # under the overhang: empty
    assert state.utilization == pytest.approx((216 + 144) / 12500)


def test_support_ratio_and_corners_follow_zhao(paper):
    state = PalletState(paper)
    state.place(HARD6, 0, 0, 0)
    extent = state.extent(SOFT6, 0)
    assert state.support(0, 0, extent) == (1.0, 4)
    ratio, corners = state.support(3, 0, extent)
    assert ratio == pytest.approx(0.5) and corners == 2
    drop, ratio_map, corner_map = state.support_maps(extent)
    assert drop[3, 0] == 6 and ratio_map[3, 0] == pytest.approx(0.5) and corner_map[3, 0] == 2
    assert ratio_map[10, 10] == 1.0 and corner_map[10, 10] == 4  # floor
    assert drop[19, 19] == 0 and drop[20, 0] == -1 and drop[0, 20] == -1


def test_bounds_and_height_limit(paper):
    state = PalletState(paper)
    with pytest.raises(PlacementError, match="off the"):
        state.place(HARD8, 0, 18, 0)
    state.place(HARD6, 0, 0, 0)
    state.place(HARD6, 0, 0, 0)
    state.place(HARD6, 0, 0, 0)
    with pytest.raises(PlacementError, match="height limit"):
        state.candidate(HARD6, 0, 0, 0)
    space = state.feasible_space(state.extent(HARD6, 0))
    assert not space[0, 0] and space[10, 10] and not space[20, 0]
    assert np.array_equal(space, state.feasible_space(state.extent(HARD6, 0)))
