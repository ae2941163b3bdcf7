"""`pallet plot`: the training figure reads from a run's first update (markers, shares, a caption)."""
from __future__ import annotations

import csv

import imageio.v3 as iio
import numpy as np
import pytest

from pallet_suite.train.plots import MARKERS_BELOW, PANELS, SHORT_UPDATES, WINDOW, draw_runs, plot_runs

COLUMNS = ["timesteps", "episodes", "mask_iou", "utilization", "infeasible_rate", "unstable_rate", "success_rate"]


def _run(folder, rows: list[dict]):
    folder.mkdir()
    (folder / "config.json").write_text("{}")
    with (folder / "updates.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    return folder


def _row(t: int, episodes: int, infeasible: float = 1.0) -> dict:
    return {"timesteps": t, "episodes": episodes, "mask_iou": 0.94, "utilization": 0.31,
            "infeasible_rate": infeasible, "unstable_rate": 1 - infeasible, "success_rate": 0.0}


@pytest.fixture
def first_update(tmp_path):
    return _run(tmp_path / "first", [_row(128, 25)])


def test_training_plot_is_a_labelled_2x2_figure(first_update, tmp_path):
    image = iio.imread(plot_runs([first_update], tmp_path / "plot.png"))
    assert image.shape[:2] == (750, 1000) and len(PANELS) == 4 and all(ylabel for _, ylabel, _ in PANELS)


def test_one_update_is_a_marker_in_every_panel_inside_the_frame(first_update):
    fig = draw_runs([first_update])
    panels = fig.axes[:4]
    for ax in panels:
        points = [line for line in ax.get_lines() if len(line.get_xdata()) == 1]
        assert points and all(line.get_marker() not in (None, "None", "") for line in points)
        low, high = ax.get_ylim()
        assert low < 0 and high > 1  # a share of 0 or 100 % is not drawn on the frame
        assert ax.get_xlim()[0] < 128 < ax.get_xlim()[1]


def test_end_reason_shares_are_written_beside_a_short_runs_points(first_update):
    ends = draw_runs([first_update]).axes[2]
    assert {text.get_text() for text in ends.texts} == {"infeasible 100%", "unstable 0%"}


def test_caption_says_how_short_a_run_is_and_what_its_points_are(first_update, tmp_path):
    text = draw_runs([first_update], ["mine"]).texts[-1].get_text()
    assert text.startswith("mine: 1 update, 128 env steps, rates over its 25 episodes")
    assert "A short run" in text
    long = _run(tmp_path / "long", [_row(128 * k, min(WINDOW, 25 * k), 0.5) for k in range(1, MARKERS_BELOW + 1)])
    fig = draw_runs([long])
    assert MARKERS_BELOW > SHORT_UPDATES and "A short run" not in fig.texts[-1].get_text()
    assert not fig.axes[2].texts  # a long series' shares show in its lines, unmarked
    assert all(line.get_marker() in (None, "None", "") for line in fig.axes[2].get_lines())


def test_first_update_draws_the_runs_colour(first_update, tmp_path):
    image = iio.imread(plot_runs([first_update], tmp_path / "plot.png"))[:620, :, :3].astype(int)  # the panels
    blue = np.abs(image - np.array([0x1F, 0x77, 0xB4])).sum(axis=2) < 40
    assert blue.sum() > 4 * 40  # a marker of about 40 px in each panel (the first run's colour)
