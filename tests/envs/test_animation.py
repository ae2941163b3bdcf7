"""Episode pictures: every GIF frame says its step and box; the last one the end, with the failing box outlined."""
from __future__ import annotations

import numpy as np
import pytest

from pallet_suite.envs.animation import episode_frames, render_frames, write_episode
from pallet_suite.planners.registry import make_planner
from pallet_suite.planners.rollout import run_episode
from pallet_suite.render import ENDED_RGBA, box_text


def _episode(scenario, planner: str, mask: str, wanted: str):
    """The first recorded episode of seeds 0-19 that ends with `wanted`."""
    for seed in range(20):
        episode = run_episode(scenario, make_planner(planner, scenario, seed=seed), seed, mask=mask, record=True)
        if episode.end_reason == wanted:
            return episode
    pytest.fail(f"no seed of 0-19 ends {wanted} with {planner} and mask {mask}")


@pytest.fixture(scope="module")
def unstable(quick):
    return _episode(quick, "random", "none", "unstable")


def _magenta(image: np.ndarray) -> int:
    return int((np.abs(image.astype(int) - np.array(ENDED_RGBA[:3]) * 255).sum(axis=2) < 60).sum())


def test_every_frame_names_its_step_and_the_box_it_placed(unstable):
    frames = episode_frames(unstable)
    steps = len(unstable.frames) - 1
    assert len(frames) == steps + 1
    assert frames[0].lines[0] == f"step 0 of {steps}: empty pallet"
    first = unstable.frames[1].placed[0]
    assert frames[1].lines[0].startswith(f"step 1 of {steps}: placed {box_text(first.box, 'inch')} at x ")
    assert f"1 of {len(unstable.frames[0].scenario.boxes)} boxes" in frames[1].lines[1]


def test_last_frame_names_the_end_and_the_verdict_against_the_threshold(quick, unstable):
    last = episode_frames(unstable)[-1]
    verdict, reason = unstable.ending.verdict, unstable.ending.verdict["reason"]
    key, limit, unit = {"drift": ("drift", quick.thresholds.drift, " inch"),
                        "tilt": ("tilt_deg", quick.thresholds.tilt_deg, "°"),
                        "sink": ("sink", quick.thresholds.sink, " inch")}[reason]
    assert last.lines[0].endswith("end unstable")
    assert f"{reason} {verdict[key]:.2f}{unit} > {limit:g}{unit}" in last.lines[1]
    assert last.highlight == len(last.state.placed) - 1 and last.state.placed[-1].box == unstable.ending.box


def test_failing_box_is_drawn_in_the_ended_colour_only_on_the_last_frame(unstable):
    images = render_frames(episode_frames(unstable), size_px=240)
    legend = max(_magenta(image) for image in images[:-1])  # every frame's legend has the ended swatch
    assert _magenta(images[-1]) > legend + 200


def test_infeasible_and_successful_endings_are_said_not_drawn(quick):
    infeasible = episode_frames(_episode(quick, "random", "heuristic", "infeasible"))[-1]
    assert infeasible.lines[0].endswith("end infeasible") and "no allowed cell for the" in infeasible.lines[1]
    assert infeasible.highlight is None
    success = episode_frames(_episode(quick, "greedy", "heuristic", "success"))[-1]
    assert success.lines[-1] == "end success: every box placed" and success.highlight is None


def test_gif_plays_at_the_asked_rate_and_size_and_png_is_a_contact_sheet(unstable, tmp_path):
    from PIL import Image

    gif = Image.open(write_episode(unstable, tmp_path / "e.gif", size_px=200, fps=4))
    assert gif.size[0] == 200 and gif.n_frames == len(unstable.frames) and gif.info["duration"] == 250
    assert Image.open(write_episode(unstable, tmp_path / "e.png")).size[0] > 200


def test_unrecorded_episode_and_bad_outputs_are_pallet_errors(quick, unstable, tmp_path):
    from dataclasses import replace

    from pallet_suite.errors import PalletError

    with pytest.raises(PalletError, match="record the episode"):
        write_episode(replace(unstable, frames=[]), tmp_path / "e.gif")
    with pytest.raises(PalletError, match="needs a .gif or .png"):
        write_episode(unstable, tmp_path / "e.mp4")
    with pytest.raises(PalletError, match="fps must be positive"):
        write_episode(unstable, tmp_path / "e.gif", fps=0)
