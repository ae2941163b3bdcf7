import pytest
import yaml

from pallet_suite.errors import ScenarioError
from pallet_suite.resources import asset
from pallet_suite.scenario import load_scenario, parse_scenario, preset_names


def test_presets_load_and_paper_matches_table_one(paper):
    assert {"paper", "real", "quick"} <= set(preset_names())
    assert paper.grid_shape == (25, 25, 20)
    assert paper.buffer_size == 5 and len(paper.orientations) == 6
    assert sorted((b.size, b.density, b.rigidity, n) for b, n in paper.catalog) == [
        ((6, 6, 4), 500, 0.5, 10), ((6, 6, 6), 500, 0.5, 10), ((6, 6, 6), 5000, 3, 10), ((8, 6, 6), 5000, 3, 10)]
    assert paper.noise.xy_std == 0.05 and paper.noise.yaw_std_deg == 5
    assert paper.max_reachable_utilization == pytest.approx(8640 / 12500)


def test_real_preset_is_the_papers_cell():
    real = load_scenario(preset="real")
    assert real.grid_shape == (24, 24, 20) and real.buffer_size == 1
    assert real.orientations == (0, 1)
    assert len(real.boxes) == 9 and len(real.catalog) == 8


def _paper_dict():
    return yaml.safe_load(asset("scenarios", "paper.yaml").read_text())


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["pallet"].pop("length"), "pallet.length"),
    (lambda d: d["pallet"].update(width=-3), "pallet.width"),
    (lambda d: d["boxes"][1].update(density=float("nan")), "boxes[1].density"),
    (lambda d: d["boxes"][0].update(size=[30, 6, 6]), "boxes[0].size"),
    (lambda d: d["boxes"][2].update(count=0), "boxes[2].count"),
    (lambda d: d.update(buffer_size="five"), "buffer_size"),
    (lambda d: d.update(orientations="sideways"), "orientations"),
    (lambda d: d["stability"].pop("sink"), "stability.sink"),
    (lambda d: d["boxes"][0].update(size=[6.5, 6, 4]), "boxes[0].size"),
    (lambda d: d.update(unit=["inch"]), "unit"),
    (lambda d: d.update(name={"a": 1}), "name"),
    (lambda d: d.update(orientations=[True]), "orientations"),
    (lambda d: d.update(buffer_size=10 ** 6), "buffer_size"),
    (lambda d: d["boxes"][0].update(count=10 ** 9), "limit of 10,000"),
    (lambda d: d["pallet"].update(length=10 ** 5, width=10 ** 5), "limit of 1,000,000"),
])
def test_invalid_scenarios_name_the_field(mutate, field):
    data = _paper_dict()
    mutate(data)
    with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario(data)


def test_unknown_preset_and_missing_file():
    with pytest.raises(ScenarioError, match="unknown preset 'nope'"):
        load_scenario(preset="nope")
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(path="/nonexistent.yaml")


@pytest.mark.parametrize("preset", ["../scenarios/paper", "/etc/passwd", ".hidden", ""])
def test_a_preset_is_a_bundled_name_not_a_path(preset):
    with pytest.raises(ScenarioError, match="a preset is a bundled scenario's name"):
        load_scenario(preset=preset)


def test_non_utf8_scenario_is_a_scenario_error(tmp_path):
    (tmp_path / "s.yaml").write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(path=tmp_path / "s.yaml")


# ---- resolve_scenario: the one rule of the gym env, the robosuite task, the CLI and the labeller ----------


def test_resolver_refuses_a_preset_and_a_scenario_together(quick):
    from pallet_suite.scenario import resolve_scenario

    for scenario in (quick, quick.to_dict(), asset("scenarios", "quick.yaml")):
        with pytest.raises(ScenarioError, match="not both"):
            resolve_scenario("paper", scenario)


def test_resolver_default_is_the_paper_preset_unless_told(paper):
    from pallet_suite.scenario import ARM_PRESET, DEFAULT_PRESET, resolve_scenario

    assert DEFAULT_PRESET == "paper" and resolve_scenario() == paper
    assert resolve_scenario(default=ARM_PRESET).name == "real"


def test_resolver_takes_every_form_of_one_scenario(quick, tmp_path):
    from pallet_suite.scenario import resolve_scenario

    file = asset("scenarios", "quick.yaml")
    forms = [resolve_scenario("quick"), resolve_scenario(str(file)), resolve_scenario(scenario=file),
             resolve_scenario(scenario="quick"), resolve_scenario(scenario=quick),
             resolve_scenario(scenario=quick.to_dict())]
    assert {(s.name, s.catalog, s.grid_shape) for s in forms} == {(quick.name, quick.catalog, quick.grid_shape)}
    assert resolve_scenario(scenario=quick) is quick


@pytest.mark.parametrize("preset, scenario, match", [
    ("", None, "an empty scenario name"),
    ("nope", None, "unknown preset 'nope'"),
    (None, " ", "an empty scenario name"),
    (None, 3, "a scenario is a Scenario, a mapping, a file or a name, got int"),
    (None, "/nonexistent.yaml", "not found"),
    (None, "elsewhere/paper", "not found"),  # a path that is not there is not the bundled name
])
def test_resolver_refuses_empty_unknown_and_ill_typed_choices(preset, scenario, match):
    from pallet_suite.scenario import resolve_scenario

    with pytest.raises(ScenarioError, match=match):
        resolve_scenario(preset, scenario)
