"""`pallet transport PLAN`: the acceleration test after EUMOS 40509 on the pile a plan builds; and
`--transport-k`, the option by which eval and deploy test every pallet they finish."""
from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable

import click

from pallet_suite.commands.options import Bundled
from pallet_suite.commands.simulate import unit_symbol


def transport_option(func: Callable) -> Callable:
    """Adds --transport-k K; goes under `scenario_options` and sets its scenario's transport test (neither
    given: as the scenario's `transport: {k: ...}` says, else no test)."""

    @click.option("--transport-k", "transport_k", type=click.FloatRange(0.0, 2.0, min_open=True), default=None,
                  help="Test every finished pallet at this acceleration (in g, 0 < K <= 2; EUMOS 40509, as `pallet "
                       "transport --k`); the summary gains the transport-safe share. Default: the scenario's "
                       "`transport: {k: ...}`, else no test.")
    @functools.wraps(func)
    def wrapper(*args, scenario, transport_k: float | None, **kwargs):
        return func(*args, scenario=scenario.with_transport(transport_k), **kwargs)  # with_transport refuses NaN

    return wrapper


def transport_line(summary: dict) -> str | None:
    """The text report's line on the transport test (the summary's keys from `placement.loop`), None without one."""
    if summary.get("transport_k") is None:
        return None
    return (f"transport-safe at {summary['transport_k']:g} g (EUMOS 40509): {summary['transport_safe']:.3f} of pallets, "
            f"complete and safe {summary['transport_safe_complete']:.3f}; "
            f"{summary['transport_s_per_pallet']:.2f} s per pallet's test")


@click.command()
@click.argument("plan", type=Bundled("plans"), metavar="PLAN")
@click.option("--k", "k", type=click.FloatRange(0.0, 2.0, min_open=True), default=None,
              help="Test at this acceleration (in g, 0 < k <= 2; 0.5 is the usual road requirement). "
                   "Default: find the pile's k-value by bisection, to 0.05 g.")
@click.option("--axis", type=click.Choice(["x", "y", "both"]), default="both", show_default=True,
              help="Directions of the pulse: x (+x and -x), y (+y and -y) or both.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.option("--render", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG of the pile before and after the test, the displaced boxes marked.")
def transport(plan: str, k: float | None, axis: str, as_json: bool, render: str | None) -> None:
    """Accelerate the pallet under PLAN's pile horizontally (to k*g within 0.05 s, 0.3 s dwell, a gentle
    release) and judge it by EUMOS 40509: permanent deformation < 5 %, elastic < 10 % of the pile's height,
    no layer shift > 2 % of its footprint. Every placement is first settled by the stability oracle; a
    plan that places nothing or collapses on the way is refused. PLAN is a plan file (as `pallet simulate`
    takes), such as `pallet eval` and `pallet deploy` write for every pallet they build (`--save-plans DIR`)."""
    from pallet_suite.commands.paths import output_file
    from pallet_suite.errors import PlanError
    from pallet_suite.physics.transport import ELASTIC_LIMIT, LAYER_SHIFT_LIMIT, PERMANENT_LIMIT, TransportTest
    from pallet_suite.plan import load_plan
    from pallet_suite.simulate import build_state

    if k is not None and not math.isfinite(k):  # FloatRange lets NaN through: it fails no comparison
        raise click.BadParameter(f"{k} is not in the range 0.0<x<=2.0.", param_hint="'--k'")
    output_file(render, "--render", (".png",))
    scenario, steps = load_plan(plan)
    if not steps:
        raise PlanError(f"{plan}: the plan places no boxes, so there is no pile to test")
    state = build_state(scenario, steps)
    test = TransportTest(state)
    if k is not None:
        result, k_value, above = test.run(k, axis), None, None
        shown = result
    else:
        k_value, result, above = test.k_value(axis)
        shown = above if above is not None else result
    report = {"plan": plan, "scenario": scenario.name, "boxes": len(state.placed), "axis": axis,
              "height": test.height, "footprint": [float(v) for v in test.footprint], "unit": scenario.unit,
              "criteria": {"elastic_below": ELASTIC_LIMIT, "permanent_below": PERMANENT_LIMIT,
                           "layer_shift_below": LAYER_SHIFT_LIMIT},
              **({"k": k, "passed": result.passed} if k is not None else {"k_value": k_value}),
              "result": result.as_dict() if result is not None else None,
              **({"first_failing": above.as_dict() if above is not None else None} if k is None else {})}
    if render:
        from pallet_suite.render import render_before_after

        worst = shown.worst
        after = state.copy()
        after.poses = worst.poses
        verdict = "passes" if shown.passed else "fails"
        render_before_after(test.rested_state(), after, render, list(worst.displaced),
                            title=f"{scenario.name}: {len(state.placed)} boxes, {shown.k:g} g {worst.direction} "
                                  f"{verdict}" + ("" if k is not None else f" (k-value {k_value:g} g)"),
                            labels=("before", f"after {shown.k:g} g {worst.direction}"))
    if as_json:
        click.echo(json.dumps(report, indent=2))
        return
    unit = unit_symbol(scenario.unit)
    click.echo(f"pile: {len(state.placed)} boxes, {test.height:g} {unit} high, footprint "
               f"{test.footprint[0]:g} x {test.footprint[1]:g} {unit}; limits: elastic < {ELASTIC_LIMIT:.0%}, "
               f"permanent < {PERMANENT_LIMIT:.0%} of the height, layer shift < {LAYER_SHIFT_LIMIT:.0%} of the footprint")
    for tested in (result, above):
        if tested is None:
            continue
        for d in tested.directions:
            mark = "passes" if d.passed else f"FAILS ({', '.join(d.failed)})"
            click.echo(f"{tested.k:4.2f} g {d.direction}: elastic {d.elastic:6.1%}  permanent {d.permanent:6.1%}  "
                       f"layer shift {d.layer_shift_max:6.1%}  peak tilt {d.peak_tilt_deg.max():5.1f} deg  {mark}"
                       + (f"  displaced: {', '.join(map(str, d.displaced))}" if d.displaced else ""))
    if k is not None:
        click.echo(f"transport-safe at {k:g} g: {result.passed}")
    else:
        click.echo(f"k-value: {k_value:g} g" + (" (passes the largest k tested)" if above is None else "")
                   + (" (fails the smallest k tested)" if result is None else ""))
    if render:
        click.echo(f"picture: {render}")
