"""A picture of a cell run: the pallet seen from above (boxes in placing order) and the tool error at each place."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from pallet_suite.pallet import box_extent  # noqa: E402
from pallet_suite.boxes import Box  # noqa: E402
from pallet_suite.scenario import Scenario  # noqa: E402


def save_run_picture(report: dict, scenario: Scenario, path: str | Path) -> Path:
    """Write a PNG of `report` (as returned by run_hardware_deploy) and return its path."""
    placed = [p for p in report["placements"] if p.get("placed")]
    summary = report["summary"]
    fig, (top, errors) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1, 1.3]})
    length, width = scenario.grid_shape[:2]
    top.add_patch(Rectangle((0, 0), length, width, fill=False, lw=2))
    cmap = plt.get_cmap("viridis")
    labels_at: dict[tuple[float, float], int] = {}
    for order, p in enumerate(placed):
        box = Box.from_dict(p["box"])
        ex, ey, ez = box_extent(box, p["orientation"], scenario.resolution)
        x, y, z = p["cell"]
        top.add_patch(Rectangle((x, y), ex, ey, facecolor=cmap((z + ez) / scenario.grid_shape[2]), alpha=0.55,
                                edgecolor="k"))
        centre = (x + ex / 2, y + ey / 2)
        stacked = labels_at.get(centre, 0)
        labels_at[centre] = stacked + 1
        top.text(centre[0], centre[1] - 1.3 * stacked, f"#{order} tag {p['tag']} z{z}", ha="center", va="center",
                 fontsize=7)
    top.set_xlim(-1, length + 1)
    top.set_ylim(-1, width + 1)
    top.set_aspect("equal")
    top.set_title(f"pallet from above: {summary['boxes_placed']}/{summary['boxes_total']} boxes, "
                  f"utilisation {summary['utilization']:.2f}", fontsize=9)
    top.set_xlabel("x (cells)")
    top.set_ylabel("y (cells)")
    indices = list(range(len(placed)))
    errors.bar(indices, [p["position_error_mm"] for p in placed], color="tab:blue", label="tool position error (mm)")
    errors.axhline(summary["tolerance_mm"], color="tab:red", ls="--", label=f"tolerance {summary['tolerance_mm']} mm")
    errors.set_yscale("log")
    errors.set_xlabel("box (placing order)")
    errors.set_ylabel("achieved vs planned place pose (mm)")
    status = summary["status"] + (f": {summary['stop_joint']}: {summary['stop_reason']}" if summary["stop_reason"]
                                  else "")
    errors.set_title(f"{status} (dry run: {summary['dry_run']})", fontsize=9)
    errors.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
