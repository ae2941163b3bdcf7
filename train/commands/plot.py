"""`pallet plot DIR [DIR ...] --out fig.png`: the paper's Figures 3-5 from training runs."""
from __future__ import annotations

import click


@click.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", default="training.png", show_default=True, type=click.Path(dir_okay=False),
              help="PNG to write.")
@click.option("--label", "labels", multiple=True, help="Legend label per run (default: folder names).")
def plot(runs, out, labels) -> None:
    """Validation IoU, end-reason rates and space utilisation over env steps, one line per run."""
    from pallet_suite.commands.paths import output_file
    from pallet_suite.errors import PalletError
    from pallet_suite.train.plots import plot_runs

    if labels and len(labels) != len(runs):
        raise PalletError(f"give one --label per run ({len(runs)}), got {len(labels)}")
    output_file(out, "--out", (".png",))
    click.echo(f"wrote {plot_runs(runs, out, labels or None)}")
