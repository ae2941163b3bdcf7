"""A picture of a cell run: the pallet seen from above and the tool error at each place.

Boxes wear the colours of every other pallet picture (`pallet_suite.render`: hue by rigidity,
lightness by density, a legend of the box types); boxes the pile check found unstable are outlined
in its `ENDED_RGBA`. The tool position error (achieved vs planned place pose) is a second,
separate colour scale, with its own colour bar marking the calibration's tolerance: a dot beside
each box's label on the pallet, and the bars of the per-box chart.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from pallet_suite.boxes import Box  # noqa: E402
from pallet_suite.pallet import box_extent  # noqa: E402
from pallet_suite.render import ENDED_RGBA, add_legend, box_colour, legend_rows  # noqa: E402
from pallet_suite.scenario import Scenario  # noqa: E402

ERROR_CMAP = "plasma"          # sequential, and no hue of the rigidity scale dominates it
LINE = 1.3                     # label line spacing on the pallet (cells)


def error_norm(errors: list[float], tolerance: float) -> LogNorm:
    """Log scale from below the smallest error (and tolerance / 100) to above the tolerance and the largest error."""
    low = min([tolerance / 100, *(e / 2 for e in errors)])
    return LogNorm(vmin=max(low, tolerance / 1e4), vmax=1.5 * max([tolerance, *errors]))


def _unstable(placement: dict) -> bool:
    return placement.get("pile") is not None and not placement["pile"]["stable"]


def _draw_pallet(ax, placed: list[dict], scenario: Scenario, colour_of_error) -> None:
    length, width = scenario.grid_shape[:2]
    ax.add_patch(Rectangle((0, 0), length, width, fill=False, lw=2))
    lines_at: dict[tuple[float, float], int] = {}
    for order, p in enumerate(placed):
        box = Box.from_dict(p["box"])
        ex, ey, _ = box_extent(box, p["orientation"], scenario.resolution)
        x, y, z = p["cell"]
        ax.add_patch(Rectangle((x, y), ex, ey, facecolor=box_colour(box, scenario.box_types), edgecolor="0.2",
                               lw=0.8, zorder=1 + z))
        if _unstable(p):  # above every box, so an unstable box low in the pile still shows
            ax.add_patch(Rectangle((x, y), ex, ey, fill=False, edgecolor=ENDED_RGBA, lw=2.5, ls="--", zorder=999))
        centre = (x + ex / 2, y + ey / 2)
        line = lines_at.get(centre, 0)
        lines_at[centre] = line + 1
        at_y = centre[1] - LINE * line
        ax.scatter([centre[0] - 2.6], [at_y], s=30, color=colour_of_error(p["position_error_mm"]), edgecolors="k",
                   linewidths=0.5, zorder=1000)
        ax.text(centre[0] - 2.0, at_y, f"#{order} tag {p['tag']} z{z}", ha="left", va="center", fontsize=7,
                zorder=1000)
    ax.set_xlim(-1, length + 1)
    ax.set_ylim(-1, width + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cells)")
    ax.set_ylabel("y (cells)")


def save_run_picture(report: dict, scenario: Scenario, path: str | Path) -> Path:
    """Write a PNG of `report` (as returned by run_hardware_deploy) and return its path."""
    placed = [p for p in report["placements"] if p.get("placed")]
    summary = report["summary"]
    tolerance = summary["tolerance_mm"]
    errors = [p["position_error_mm"] for p in placed]
    norm = error_norm(errors, tolerance)
    cmap = plt.get_cmap(ERROR_CMAP)

    def colour_of_error(error: float):
        return cmap(norm(max(error, norm.vmin)))

    unstable = any(_unstable(p) for p in placed)
    rows = legend_rows(scenario, ended=unstable)
    legend_in = 0.25 * rows + 0.15
    fig = plt.figure(figsize=(12, 5.0 + legend_in))
    grid = fig.add_gridspec(1, 2, width_ratios=[1, 1.3], left=0.06, right=0.93, top=0.9,
                            bottom=(legend_in + 0.45) / (5.0 + legend_in), wspace=0.15)
    top, bars = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    _draw_pallet(top, placed, scenario, colour_of_error)
    top.set_title(f"pallet from above: {summary['boxes_placed']}/{summary['boxes_total']} boxes, "
                  f"utilisation {summary['utilization']:.2f}", fontsize=9)
    indices = list(range(len(placed)))
    bars.bar(indices, [max(e, norm.vmin) for e in errors], color=[colour_of_error(e) for e in errors],
             edgecolor=[ENDED_RGBA if _unstable(p) else "0.2" for p in placed],
             linewidth=[2.5 if _unstable(p) else 0.5 for p in placed])
    bars.axhline(tolerance, color="k", ls="--", lw=1, label=f"tolerance {tolerance:g} mm")
    bars.set_yscale("log")
    bars.set_ylim(norm.vmin, norm.vmax)
    bars.set_xticks(indices, [f"#{i}\ntag {p['tag']}" for i, p in zip(indices, placed)], fontsize=7)
    bars.set_xlabel("box (placing order)")
    bars.set_ylabel("tool position error: achieved vs planned place pose (mm)", fontsize=8)
    status = summary["status"] + (f": {summary['stop_joint']}: {summary['stop_reason']}" if summary["stop_reason"]
                                  else "")
    bars.set_title(f"{status} (dry run: {summary['dry_run']})", fontsize=9)
    bars.legend(fontsize=8, loc="upper left")
    scale = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=bars, fraction=0.05, pad=0.02)
    scale.set_label("tool position error (mm)")
    scale.ax.axhline(tolerance, color="k", ls="--", lw=1.5)
    extra = [(ENDED_RGBA, "outline: unstable in the pile check")] if unstable else []
    add_legend(fig, scenario, extra=extra, y=0.01)
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
