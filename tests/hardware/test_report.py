"""The hardware run picture: the shared box colours, the unstable outline, and the tool-error colour scale."""
from __future__ import annotations

import numpy as np
from matplotlib.image import imread

from pallet_suite.hardware.report import error_norm, save_run_picture
from pallet_suite.render import ENDED_RGBA, box_colour


def _report(real, unstable: bool) -> dict:
    box = real.box_types[0]
    placements = [{"box": box.to_dict(), "orientation": 0, "cell": [0, 0, 0], "tag": 4, "placed": True,
                   "position_error_mm": 0.05, "pile": {"stable": not unstable, "reason": "sink" if unstable else None}},
                  {"box": box.to_dict(), "orientation": 0, "cell": [0, 0, 0], "tag": 5, "placed": False,
                   "position_error_mm": None}]
    summary = {"boxes_placed": 1, "boxes_total": 2, "utilization": 0.1, "tolerance_mm": 2.0, "status": "safe_stop",
               "stop_joint": "wrist_1_joint", "stop_reason": "heartbeat lost", "dry_run": True}
    return {"summary": summary, "placements": placements}


def _has(image: np.ndarray, rgb, tol: float = 0.02) -> bool:
    return bool((np.abs(image[..., :3] - np.asarray(rgb[:3])).max(axis=2) < tol).any())


def test_boxes_wear_the_shared_colours_and_unstable_ones_are_outlined(real, tmp_path):
    stable = imread(save_run_picture(_report(real, unstable=False), real, tmp_path / "stable.png"))
    assert _has(stable, box_colour(real.box_types[0], real.box_types)) and not _has(stable, ENDED_RGBA)
    unstable = imread(save_run_picture(_report(real, unstable=True), real, tmp_path / "unstable.png"))
    assert _has(unstable, ENDED_RGBA)


def test_error_scale_spans_errors_and_tolerance():
    norm = error_norm([0.01, 0.07], tolerance=2.0)
    assert norm.vmin < 0.01 and norm.vmax > 2.0
    assert error_norm([3.0], tolerance=2.0).vmax > 3.0
    assert error_norm([0.0], tolerance=2.0).vmin > 0  # an exact place still fits a log scale


def test_a_run_that_placed_nothing_still_draws(real, tmp_path):
    report = _report(real, unstable=False)
    report["placements"] = report["placements"][1:]
    assert save_run_picture(report, real, tmp_path / "none.png").stat().st_size > 0
