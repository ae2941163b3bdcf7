"""`pallet simulate PLAN`: judge every placement of a plan with MuJoCo physics.

Exit codes a script can use: 0 the plan stands (every placement stable), PLAN_COLLAPSES (1) the
simulation ran and the pile collapses (the report is printed in full first), 2 bad input.
"""
from __future__ import annotations

import json
from typing import TYPE_CHECKING

import click

from pallet_suite.commands.options import Bundled

if TYPE_CHECKING:
    from pallet_suite.scenario import Scenario
    from pallet_suite.simulate import SimulationReport

UNIT_SYMBOLS = {"inch": "in"}
PLAN_COLLAPSES = 1


def unit_symbol(unit: str) -> str:
    """How a scenario's length unit ("inch", "m", "cm", "mm") is written after a number."""
    return UNIT_SYMBOLS.get(unit, unit)


@click.command()
@click.argument("plan", type=Bundled("plans"), metavar="PLAN")
@click.option("--json", "as_json", is_flag=True, help="Print the contract JSON report.")
@click.option("--execution-noise/--exact-execution", "execution_noise", default=None,
              help="Drop each box with placement noise, or exactly (default: as the plan's scenario says).")
@click.option("--noise-seed", type=click.IntRange(0), default=None,
              help="Seed of the execution noise (implies --execution-noise unless --exact-execution; default 0).")
@click.option("--render", type=click.Path(dir_okay=False), default=None, help="Write a PNG of the final pallet.")
def simulate(plan: str, as_json: bool, execution_noise: bool | None, noise_seed: int | None,
             render: str | None) -> None:
    """Drop each box of PLAN onto the pallet in order and report whether the pile holds.

    Exit code 0 when the plan stands, 1 when it ran and a placement collapses (after the report),
    2 on bad input.
    """
    from pallet_suite.commands.paths import output_file
    from pallet_suite.plan import load_plan
    from pallet_suite.simulate import simulate_plan

    output_file(render, "--render", (".png",))
    scenario, steps = load_plan(plan)
    if execution_noise is None and noise_seed is not None:
        execution_noise = True
    scenario = scenario.with_execution_noise(execution_noise)
    if noise_seed is None and not scenario.execution_noise.exact:
        noise_seed = 0
    report = simulate_plan(scenario, steps, noise_seed=noise_seed)
    if render:
        from pallet_suite.render import render_pallet

        ended = None  # the collapsing placement, drawn outlined with its verdict against the threshold
        if report.first_unstable is not None:
            step = steps[report.first_unstable]
            ended = (report.state.candidate(step.box, step.orientation, *step.cell), report.steps[-1])
        verdict = "stable" if report.stable else f"collapses at placement {report.first_unstable}"
        render_pallet(report.state, render, ended=ended,
                      title=f"{scenario.name}: {len(report.steps)} placements, {verdict}")
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2))
    else:
        _print_report(scenario, report, render)
    if not report.stable:
        click.get_current_context().exit(PLAN_COLLAPSES)


def _print_report(scenario: "Scenario", report: "SimulationReport", render: str | None) -> None:
    """The human-readable report: the limits, one line per placement, the verdict."""
    unit, limits = unit_symbol(scenario.unit), scenario.thresholds
    click.echo(f"limits per box: drift {limits.drift:g} {unit}, tilt {limits.tilt_deg:g} deg, sink {limits.sink:g} {unit}")
    for step in report.steps:
        mark = "ok" if step["stable"] else f"UNSTABLE ({step['reason']} over its limit)"
        click.echo(f"#{step['index']:<3d} z={step['z']:6.2f} {unit}  drift={step['drift']:.3f} {unit}  "
                   f"tilt={step['tilt_deg']:5.2f} deg  sink={step['sink']:.3f} {unit}  {mark}")
    click.echo(f"stable: {report.stable}  utilization: {report.state.utilization:.3f}"
               + (f"  first unstable: {report.first_unstable}" if not report.stable else ""))
    if render:
        click.echo(f"picture: {render}")
