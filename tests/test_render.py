"""Pallet pictures: the MuJoCo render carries its caption; the caption defaults to boxes and utilisation."""
import imageio.v3 as iio
import numpy as np

from pallet_suite.pallet import PalletState
from pallet_suite.random_piles import random_grid_pile
from pallet_suite.render import caption, render_pallet


def test_caption_defaults_to_count_and_utilisation(quick):
    state, _ = random_grid_pile(quick, 3, np.random.default_rng(0))
    assert caption(state) == f"3 boxes, utilisation {state.utilization:.2f}"
    assert caption(state, "mine") == "mine"


def test_picture_has_a_caption_strip_above_the_render(quick, tmp_path):
    state, _ = random_grid_pile(quick, 2, np.random.default_rng(1))
    blank = iio.imread(render_pallet(PalletState(quick), tmp_path / "blank.png", title=" "))
    titled = iio.imread(render_pallet(state, tmp_path / "titled.png", title="two boxes"))
    strip = slice(0, 30)
    assert titled.shape == blank.shape
    assert titled[strip].min() < 100 <= blank[strip, :, :3].min()  # dark text on white only with a title


def test_colour_hue_follows_rigidity_and_lightness_density():
    from pallet_suite.boxes import Box
    from pallet_suite.render import box_colour

    types = [Box((6, 6, 6), 500, 0.5), Box((6, 6, 6), 5000, 0.5), Box((6, 6, 6), 500, 3), Box((6, 6, 6), 5000, 3)]
    soft_light, soft_heavy, hard_light, hard_heavy = (np.array(box_colour(b, types)[:3]) for b in types)
    assert soft_light[2] > soft_light[0] and hard_light[0] > hard_light[2]     # soft blue, hard orange
    assert soft_light.sum() > soft_heavy.sum() and hard_light.sum() > hard_heavy.sum()  # heavy is darker


def test_legend_groups_types_by_material_and_names_sizes():
    from pallet_suite.render import legend_entries
    from pallet_suite.scenario import load_scenario

    entries = legend_entries(load_scenario(preset="paper"))
    assert [text for _, text in entries] == ["rigidity 0.5, 500 kg/m³: 6x6x4, 6x6x6 inch",
                                             "rigidity 3, 5000 kg/m³: 6x6x6, 8x6x6 inch"]


def test_ended_box_is_outlined_named_and_shown_after_the_collapse(quick, tmp_path):
    from pallet_suite.boxes import Box
    from pallet_suite.physics.oracle import StabilityOracle, commit
    from pallet_suite.render import ENDED_RGBA, Ending, collapsed_state

    oracle = StabilityOracle(quick)
    state = PalletState(quick)
    soft = state.candidate(Box((6, 6, 4), 500, 0.5), 0, 0, 0)
    commit(state, soft, oracle.judge(state, soft))
    hard = state.candidate(Box((6, 6, 4), 5000, 3), 0, 0, 0)
    verdict = oracle.judge(state, hard)
    assert not verdict.stable and verdict.reason == "sink"
    text = Ending.of(hard, verdict).text(quick)
    assert f"sink {verdict.sink:.2f} inch > 0.5 inch" in text
    after, drop = collapsed_state(state, hard)
    assert drop > 2 * verdict.sink  # settled to rest, well past the moment the threshold was crossed
    picture = iio.imread(render_pallet(state, tmp_path / "ended.png", ended=(hard, verdict)))[:, :, :3]
    magenta = np.abs(picture.astype(int) - np.array(ENDED_RGBA[:3]) * 255).sum(axis=2) < 60
    assert magenta.sum() > 500


def test_stacked_boxes_of_one_type_keep_a_visible_seam(quick):
    from pallet_suite.boxes import Box
    from pallet_suite.render import _camera, project, render_mujoco

    state = PalletState(quick)
    box = Box((6, 6, 4), 500, 0.5)
    for _ in range(2):
        state.add(state.candidate(box, 0, 0, 0))
    image = render_mujoco(state, width=400, height=300).astype(int)
    metres = quick.metres_per_unit
    # The camera looks from the +x, +y side: the seam between the two boxes on their x = 6 in face.
    u, v = project(_camera(quick), (6 * metres, 3 * metres, 4 * metres), 400, 300)
    seam = image[int(v) - 3:int(v) + 4, int(u) - 2:int(u) + 3].sum(axis=2).min()
    face = image[int(v) + 12:int(v) + 18, int(u) - 2:int(u) + 3].sum(axis=2).min()  # the lower box's face
    assert seam < 0.5 * face
