"""Transport in the metrics: the scenario's `transport: {k}`, each finished pallet's verdict, the summary's
transport-safe shares, `--transport-k` on eval, and the units of deploy's text report."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.commands.deploy import figure
from pallet_suite.errors import ScenarioError
from pallet_suite.physics.transport import pallet_verdict
from pallet_suite.placement.loop import SUMMARY_KEYS, transport_summary
from pallet_suite.scenario import load_scenario, parse_scenario
from pallet_suite.simulate import build_state
from tests.physics.test_transport import HEAVY, SCENARIO, pile


def test_the_scenario_names_its_transport_test_strictly() -> None:
    data = load_scenario(preset="real").to_dict()
    assert "transport" not in data and load_scenario(preset="real").transport_k is None
    data["transport"] = {"k": 0.5}
    scenario = parse_scenario(data)
    assert scenario.transport_k == 0.5 and parse_scenario(scenario.to_dict()) == scenario
    for bad, message in (({"k": 0}, "transport.k"), ({"k": 2.5}, "transport.k"), ({"k": "x"}, "transport.k"),
                         ({}, "transport.k' is missing"), ({"kg": 0.5}, "did you mean 'k'"), (0.5, "mapping")):
        data["transport"] = bad
        with pytest.raises(ScenarioError, match=message):
            parse_scenario(data)
    with pytest.raises(ScenarioError, match="transport.k"):
        scenario.with_transport(float("nan"))


def test_a_pallets_verdict_stops_at_the_first_failing_direction() -> None:
    state = pile((HEAVY, (9, 9), 0)).state
    holds = pallet_verdict(state, 0.5)
    assert holds["passed"] and holds["failed"] == [] and holds["direction"] is None and holds["seconds"] > 0
    slides = pallet_verdict(state, 0.7)
    assert not slides["passed"] and "permanent" in slides["failed"] and slides["direction"] == "+x"
    tested = pile((HEAVY, (9, 9), 0)).run(0.7, "both", early_exit=True)
    assert [d.direction for d in tested.directions] == ["+x"]  # the verdict is known: no other direction runs
    assert len(pile((HEAVY, (9, 9), 0)).run(0.5, "both", early_exit=True).directions) == 4
    empty = pallet_verdict(build_state(SCENARIO, []), 0.5)
    assert not empty["passed"] and "empty" in empty["reason"]


def test_a_remembered_verdict_belongs_to_its_scenario() -> None:
    """The same box in the same pose on a slipperier pallet slides at 0.5 g: the verdict kept for the first
    scenario must not answer for the second, and a caller changing a verdict changes no remembered one."""
    holds = pallet_verdict(pile((HEAVY, (9, 9), 0)).state, 0.5)
    data = SCENARIO.to_dict()
    data["physics"]["friction"] = {"box_box": 0.5, "box_pallet": 0.3}
    state = pile((HEAVY, (9, 9), 0)).state
    slippery = state.copy()
    slippery.scenario = parse_scenario(data)
    assert holds["passed"] and not pallet_verdict(slippery, 0.5)["passed"]
    failing = pallet_verdict(slippery, 0.5)
    failing["failed"].append("edited")
    assert "edited" not in pallet_verdict(slippery, 0.5)["failed"]


def test_the_summary_shares_count_tested_pallets() -> None:
    assert {"transport_k", "transport_safe", "transport_safe_complete", "transport_s_per_pallet"} <= set(SUMMARY_KEYS)
    verdicts = [{"k": 0.5, "passed": p, "seconds": s} for p, s in ((True, 1.0), (True, 3.0), (False, 2.0))]
    shares = transport_summary([*verdicts, None], [False, True, True, True])
    assert shares == {"transport_k": 0.5, "transport_safe": 2 / 3, "transport_safe_complete": 1 / 3,
                      "transport_s_per_pallet": 2.0}
    assert set(transport_summary([None], [True]).values()) == {None}


def test_eval_tests_every_pallet_at_the_asked_k() -> None:
    result = CliRunner().invoke(main, ["eval", "--planner", "dbl", "--preset", "real", "--episodes", "2",
                                       "--workers", "1", "--transport-k", "0.5", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    pallets = out["transport_pallets"]
    assert out["transport_k"] == 0.5 and [p["seed"] for p in pallets] == [0, 1]
    assert out["transport_safe"] == sum(p["transport"]["passed"] for p in pallets) / 2
    assert out["transport_s_per_pallet"] > 0
    text = CliRunner().invoke(main, ["eval", "--planner", "dbl", "--preset", "real", "--episodes", "1",
                                     "--workers", "1", "--transport-k", "0.5"])
    assert text.exit_code == 0 and "transport-safe at 0.5 g" in text.output
    plain = json.loads(CliRunner().invoke(main, ["eval", "--planner", "dbl", "--preset", "real", "--episodes", "1",
                                                 "--workers", "1", "--json"]).output)
    assert plain["transport_k"] is None and "transport_pallets" not in plain


@pytest.mark.parametrize("k", ["0", "-1", "2.5", "nan"])
def test_a_bad_transport_k_is_one_line_and_exit_2(k: str) -> None:
    result = CliRunner().invoke(main, ["eval", "--planner", "dbl", "--preset", "real", "--episodes", "1",
                                       "--transport-k", k])
    assert result.exit_code == 2, result.output
    assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output


def test_deploy_text_figures_carry_their_units() -> None:
    assert figure("max_position_error_mm", 0.055226704601502585, "in") == "0.05523 mm"
    assert figure("s_per_placement", 1.4250880730014615, "in") == "1.425 s"
    assert figure("plan_latency_ms_median", 62.6123, "in") == "62.61 ms" and figure("transport_k", 0.5, "in") == "0.5 g"
    assert figure("pose_error_xy_max", 163.43793087999984, "in") == "163.4 in"
    assert figure("pile", {"drift": 0.012345678, "tilt_deg": 1.23456, "stable": True}, "in") == \
        "{drift: 0.01235 in, tilt_deg: 1.235 deg, stable: True}"
    assert figure("success_rate", 1.0, "in") == "1" and figure("placements", 9, "in") == "9"
