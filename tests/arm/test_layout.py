"""The Palletize layout is the cell geometry's: pallet and buffer where the reach model plans for them."""
from __future__ import annotations

import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the task lazily)
from pallet_suite.errors import PalletError
from pallet_suite.motion.geometry import load_cell_geometry
from pallet_suite.scenario import load_scenario

robosuite = pytest.importorskip("robosuite")


def test_pallet_and_slot_stand_where_the_cell_puts_them_relative_to_the_base():
    env = robosuite.make("Palletize", robots="UR5e", preset="real")
    env.reset()
    geometry, base = load_cell_geometry("cell"), env.robots[0].base_pos
    np.testing.assert_allclose(env.pallet_origin - base, geometry.pallet.origin, atol=1e-9)
    np.testing.assert_allclose(env.slot_positions[0] - base, geometry.buffer_slots[0].origin, atol=1e-9)
    model = env.sim.model._model
    table = model.geom("buffer_table0")
    assert model.geom_pos[table.id][2] + model.geom_size[table.id][2] == pytest.approx(env.slot_positions[0][2])
    assert np.abs(env.sim.data.qpos[:6] - geometry.home).max() < 1e-9  # the UR5e starts at the cell's home


def test_a_grid_the_cell_does_not_share_is_refused():
    """A scenario without an arm is laid out on the bundled `cell`; a 2 in grid does not fit its 1 in one."""
    data = load_scenario(preset="real").to_dict()
    del data["arm"]
    data["pallet"] = {**data["pallet"], "length": 48, "width": 48, "resolution": 2}
    with pytest.raises(PalletError, match="m per grid cell"):
        robosuite.make("Palletize", robots="UR5e", scenario=data)


def _table_footprint(env) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre, half sizes, yaw) of buffer table 0's top face in the world x-y plane."""
    model = env.sim.model._model
    table = model.geom("buffer_table0").id
    w, _, _, z = model.geom_quat[table]
    return model.geom_pos[table][:2].copy(), model.geom_size[table][:2].copy(), float(2 * np.arctan2(z, w))


def test_the_buffer_table_holds_the_largest_carton_and_leaves_the_pallet_free():
    """holdout_cartons' 16 x 12 in cartons once got a table sized for any yaw (16 in x sqrt 2), which reached 7 cm
    over the pallet's far edge 10 cm above its top: a 5 in carton put down there rested tilted on the table."""
    from pallet_suite.arm.environments.palletize import rectangles_overlap

    env = robosuite.make("Palletize", robots="UR5e", preset="holdout_cartons")
    centre, half, yaw = _table_footprint(env)
    largest = np.max([[b.size[0], b.size[1]] for b in env.box_types], axis=0) * env.scenario.metres_per_unit / 2
    assert np.all(half >= largest)  # every carton arrives square to the slot and stands wholly on the table
    pallet_half = env.pallet_size_m / 2
    assert not rectangles_overlap(env.pallet_origin[:2] + pallet_half, pallet_half, 0.0, centre, half, yaw)


@pytest.mark.parametrize("size, refused", [((24, 12, 6), False), ((12, 24, 6), True), ((24, 20, 6), True)])
def test_boxes_too_large_for_the_cell_s_buffer_slot_are_refused(size, refused):
    """The cell's slot stands off the pallet's +y side: a carton long along x arrives on a table that stays
    clear of the pallet, the same carton long along y (or a wide one) would need a table reaching over it."""
    data = load_scenario(preset="real").to_dict()
    data.update(name="long", boxes=[{"size": list(size), "density": 200, "rigidity": 2, "count": 1}])
    if refused:
        with pytest.raises(PalletError, match="reaches over the pallet"):
            robosuite.make("Palletize", robots="UR5e", scenario=data)
    else:
        assert robosuite.make("Palletize", robots="UR5e", scenario=data).table_half_size[0] > 0.3


@pytest.mark.parametrize("centre_b, half_b, yaw_b, overlap", [
    ((2.5, 0.0), (0.4, 0.4), 0.0, False),              # clear along x
    ((1.9, 0.0), (1.0, 0.2), 0.0, True),
    ((2.0, 0.0), (1.0, 0.2), 0.0, False),              # edges touch: no shared area
    ((1.5, 0.5), (0.5, 0.5), np.pi / 4, True),         # a turned square's corner reaches in past the edge
    ((1.6, 1.6), (0.5, 0.5), np.pi / 4, False),        # its bounding box overlaps the corner, its area does not
    ((1.4, 1.4), (0.5, 0.5), 0.0, True),
])
def test_rectangles_overlap_only_when_they_share_area(centre_b, half_b, yaw_b, overlap):
    from pallet_suite.arm.environments.palletize import rectangles_overlap

    assert rectangles_overlap((0.0, 0.0), (1.0, 1.0), 0.0, centre_b, half_b, yaw_b) is overlap
    assert rectangles_overlap(centre_b, half_b, yaw_b, (0.0, 0.0), (1.0, 1.0), 0.0) is overlap
