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
