"""The per-cell encoding (`pallet_suite.cells`) and greedy's terms (`cell_terms`) equal a straightforward
reference that works out every channel corner by corner from the heightmap and the voxels, on random piles
of the `paper` and `real` catalogues: bit for bit, except the two float32 means of the tops' rigidity and
density, whose sums numpy orders its own way (on `paper` their values sum exactly, so they too are equal bit
for bit; `tests/planners/test_recorded_choices.py` pins every channel on both catalogues to the code before
the encoding was sped up). An encoding that shares a state's work between options (one `context` for the
whole buffer) equals one made from scratch for each option."""
from __future__ import annotations

import numpy as np
import pytest

from pallet_suite.boxes import Box
from pallet_suite.cells import BOX, CONTEXT, EXTRA, NAMES, OptionEncoder
from pallet_suite.pallet import PalletState
from pallet_suite.planners.features import TERMS, cell_terms
from pallet_suite.random_piles import random_grid_pile
from pallet_suite.scenario import Scenario, load_scenario

PILES = 4  # random piles per catalogue, from empty to nearly every box placed
FLOAT32_SUMS = ("top_rigidity_mean", "top_density_mean")


def _top(pallet: PalletState, channel: int, x: int, y: int) -> float:
    """The voxel value of the top box of column (x, y), 0 where it is empty."""
    z = int(pallet.heightmap[x, y])
    return float(pallet.voxels[channel, x, y, z - 1]) if z > 0 else 0.0


def _contact(pallet: PalletState, x: int, y: int, extent: tuple[int, int, int], z: int) -> float:
    """Share of the box's side faces touching a wall or a neighbouring stack, side by side."""
    lx, ly, lz = extent
    length, width, height = pallet.shape
    wall = 4 * height

    def column(i: int, j: int) -> int:
        return int(pallet.heightmap[i, j]) if 0 <= i < length and 0 <= j < width else wall

    sides = ([column(x - 1, y + j) for j in range(ly)] + [column(x + lx, y + j) for j in range(ly)]
             + [column(x + i, y - 1) for i in range(lx)] + [column(x + i, y + ly) for i in range(lx)])
    return sum(min(max(h - z, 0), lz) for h in sides) / (2 * (lx + ly) * lz)


def reference(encoder: OptionEncoder, pallet: PalletState, box: Box,
              orientation: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(channels, fits, greedy terms) of one option, corner by corner (see `pallet_suite.cells`)."""
    scales = encoder.scales
    length, width, height = pallet.shape
    lx, ly, lz = extent = pallet.extent(box, orientation)
    step = encoder.context(pallet).step
    channels = np.zeros((len(NAMES), length, width), dtype=np.float32)
    terms = {name: np.zeros((length, width)) for name in TERMS}
    fits = np.zeros((length, width), dtype=bool)
    area, rs = lx * ly, scales.rigidity
    hx, hy = max(lx // 2, 1), max(ly // 2, 1)
    f32 = np.float32
    for x in range(length - lx + 1):
        for y in range(width - ly + 1):
            patch = pallet.heightmap[x:x + lx, y:y + ly]
            z = int(patch.max())
            touching = patch == z
            floor = z == 0
            count = int(touching.sum())
            cells = [(x + i, y + j) for i in range(lx) for j in range(ly) if touching[i, j]]
            top_rigidity = [_top(pallet, 1, i, j) for i, j in cells]
            hard = [pallet.heightmap[i, j] > 0 and r >= step.hard_rigidity for (i, j), r in zip(cells, top_rigidity)]
            soft = [pallet.heightmap[i, j] > 0 and not h for (i, j), h in zip(cells, hard)]
            headroom = height - (z + lz)
            term = {"drop": z / height, "top": (z + lz) / height, "gap": (z * area - int(patch.sum())) / (area * lz),
                    "contact": _contact(pallet, x, y, extent, z), "corner": (x + y) / max(1, length + width - 2),
                    "headroom": headroom / height if 0 < headroom < step.smallest_side else 0.0,
                    "support": 1.0 if floor else count / area, "on_soft": sum(soft) / area,
                    "on_hard": sum(hard) / area, "floor": float(floor)}
            for name in TERMS:
                terms[name][x, y] = term[name]
            if z + lz > height:
                continue
            fits[x, y] = True
            rigidity_sum = f32(0)
            density_sum = f32(0)
            for (i, j), r in zip(cells, top_rigidity):
                rigidity_sum += f32(r)
                density_sum += f32(_top(pallet, 0, i, j))
            columns = [float(r) for i in range(x, x + lx) for j in range(y, y + ly) if pallet.heightmap[i, j] > 0
                       for r in pallet.voxels[1, i, j] if r > 0]
            extra = {"corners": 1.0 if floor else (f32(touching[0, 0]) + touching[0, -1] + touching[-1, 0]
                                                   + touching[-1, -1]) / f32(4),
                     "support_x_low": touching[:hx].sum() / (hx * ly), "support_x_high": touching[lx - hx:].sum() / (hx * ly),
                     "support_y_low": touching[:, :hy].sum() / (lx * hy), "support_y_high": touching[:, ly - hy:].sum() / (lx * hy),
                     "top_rigidity_mean": float(rigidity_sum) / max(count, 1) / rs,
                     "top_rigidity_min": f32(min(min(top_rigidity), rs)) / f32(rs),
                     "column_rigidity_min": f32(min(min(columns), rs)) / f32(rs) if columns else 1.0,
                     "top_density_mean": float(density_sum) / max(count, 1) / scales.density}
            for name in EXTRA:
                value = extra[name]
                if floor and name not in ("column_rigidity_min", "top_density_mean"):
                    value = 1.0
                if floor and name == "top_density_mean":
                    value = 0.0
                channels[NAMES.index(name), x, y] = value
            constant = {"strength": scales.strength_of(box), "density": box.density / scales.density,
                        "rigidity": box.rigidity / scales.rigidity, "mass": box.density * box.volume / scales.mass,
                        "length": lx / length, "width": ly / width, "height": lz / height,
                        "hard_left": step.hard_left, "utilization": pallet.utilization}
            for name in BOX + CONTEXT:
                channels[NAMES.index(name), x, y] = constant[name]
            for name in TERMS:
                channels[NAMES.index(name), x, y] = term[name]
    return channels, fits, terms


def _piles(scenario: Scenario) -> list[PalletState]:
    rng = np.random.default_rng(3)
    most = len(scenario.boxes) - scenario.buffer_size
    return [random_grid_pile(scenario, int(round(most * k / (PILES - 1))), rng)[0] for k in range(PILES)]


@pytest.mark.parametrize("name", ["paper", "real"])
def test_encoding_and_terms_equal_the_corner_by_corner_reference(name):
    scenario = load_scenario(preset=name)
    encoder = OptionEncoder(scenario)
    compared = 0
    for pallet in _piles(scenario):
        context = encoder.context(pallet)  # shared by every option of the state, as the observation does
        for box in scenario.box_types:
            for orientation in scenario.orientations:
                channels, fits = encoder.encode(pallet, box, orientation, context)
                want_channels, want_fits, want_terms = reference(encoder, pallet, box, orientation)
                np.testing.assert_array_equal(fits, want_fits)
                for i, channel in enumerate(NAMES):
                    if channel in FLOAT32_SUMS and name != "paper":
                        np.testing.assert_allclose(channels[i], want_channels[i], rtol=1e-5, err_msg=channel)
                    else:
                        np.testing.assert_array_equal(channels[i], want_channels[i], err_msg=channel)
                extent = pallet.extent(box, orientation)
                terms = cell_terms(pallet, extent, pallet.drop_map(extent), context.step)
                for term in TERMS:
                    assert terms[term].dtype == np.float64
                    np.testing.assert_array_equal(terms[term], want_terms[term], err_msg=term)
                compared += 1
    assert compared == PILES * len(scenario.box_types) * len(scenario.orientations)


def test_a_shared_context_encodes_as_a_fresh_one():
    scenario = load_scenario(preset="paper")
    encoder = OptionEncoder(scenario)
    for pallet in _piles(scenario):
        context = encoder.context(pallet)
        for box in scenario.box_types:
            for orientation in scenario.orientations:
                shared, fresh = encoder.encode(pallet, box, orientation, context), encoder.encode(pallet, box, orientation)
                assert shared[0].tobytes() == fresh[0].tobytes() and np.array_equal(shared[1], fresh[1])
        assert context.footprints  # the state's footprints were worked out once and kept
