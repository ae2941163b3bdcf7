"""`pallet label-audit`: how far the physics labels and their shortcuts can be trusted, on random-play states."""
from __future__ import annotations

import json

import click

from pallet_suite.commands.options import scenario_options


@click.command("label-audit")
@scenario_options(default="paper")
@click.option("--states", "count", default=50, show_default=True, type=click.IntRange(1),
              help="Random-play states to study.")
@click.option("--cells-per-map", default=10, show_default=True, type=click.IntRange(1),
              help="Shortcut cells of each kind simulated per state.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0))
@click.option("--json", "as_json", is_flag=True, help="Print the whole study as JSON.")
def label_audit(scenario, count: int, cells_per_map: int, seed: int, as_json: bool) -> None:
    """Check the physics labels on random-play states: shortcut disagreement, heuristic vs physics.

    Simulates cells that the labeller's shortcuts decide without simulation (pallet floor: stable;
    under 25 % support: unstable; lids that cannot carry the box: unstable; the stand rule: stable)
    and counts disagreements, then scores Zhao et al.'s heuristic mask against the physics labels
    (IoU, precision, recall, maps where it is a subset).
    """
    from tqdm import tqdm

    from pallet_suite.labelling.validation import study

    result = study(scenario, count, seed, cells_per_map,
                   progress=lambda items, stage, total: tqdm(items, desc=stage, total=total, unit="state"))
    if as_json:
        click.echo(json.dumps(result, indent=2))
        return
    for name, d in result["shortcuts"].items():
        click.echo(f"shortcut {name:12s} disagrees with simulation on {d['disagree']}/{d['sampled']} cells "
                   f"({100 * d['rate']:.1f} %)")
    h = result["heuristic_vs_physics"]
    click.echo(f"heuristic vs physics: IoU {h['iou']:.3f}  precision {h['precision']:.3f}  recall {h['recall']:.3f}"
               f"  heuristic a subset of physics in {100 * h['subset_maps']:.0f} % of {int(h['maps'])} maps")
