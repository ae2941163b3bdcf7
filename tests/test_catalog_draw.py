"""`catalog_draw:` (pallet_suite/catalog_draw.py): the block's checks, what a draw may hold, seeding, round trip."""
import copy
import math

import numpy as np
import pytest

from pallet_suite.boxes import Box
from pallet_suite.catalog_draw import DRAW_KEYS, CatalogDraw, parse_catalog_draw
from pallet_suite.errors import ScenarioError
from pallet_suite.scenario import load_scenario, parse_scenario

DRAW = {"types": [2, 6], "side": [4, 13], "height": [2, 10], "density": [100, 5000], "rigidity": [0.5, 3],
        "fill": [0.5, 0.7], "max_boxes": 60}
PALLET = (25.0, 25.0, 20.0)


@pytest.fixture(scope="module")
def general():
    return load_scenario(preset="general")


def _with(general, **changes):
    """general.yaml's dict with its catalog_draw block changed (a value None: the key removed)."""
    data = copy.deepcopy(general.to_dict())
    for key, value in changes.items():
        if value is None:
            data["catalog_draw"].pop(key)
        else:
            data["catalog_draw"][key] = value
    return data


# ---- parsing ---------------------------------------------------------------------------------------------------
def test_general_yaml_parses_to_its_ranges(general):
    draw = general.catalog_draw
    assert isinstance(draw, CatalogDraw)
    assert draw.types == (2, 6) and draw.side == (4, 13) and draw.height == (2, 10)
    assert draw.density == (100, 5000) and draw.rigidity == (0.5, 3) and draw.fill == (0.5, 0.7)
    assert draw.max_boxes == 60 and draw.resolution == general.resolution
    assert draw.pallet_volume == pytest.approx(25 * 25 * 20)


@pytest.mark.parametrize("changes, field, words", [
    ({"colour": [1, 2]}, "catalog_draw.colour", "unknown"),
    ({"side": [8, 4]}, "catalog_draw.side", "low <= high"),
    ({"height": [9, 3]}, "catalog_draw.height", "low <= high"),
    ({"density": [3000, 200]}, "catalog_draw.density", "low <= high"),
    ({"rigidity": [3, 1]}, "catalog_draw.rigidity", "low <= high"),
    ({"fill": [0.7, 0.5]}, "catalog_draw.fill", "low <= high"),
    ({"side": [4.5, 13]}, "catalog_draw.side", "multiple of the resolution"),
    ({"side": [4, 12.25]}, "catalog_draw.side", "multiple of the resolution"),
    ({"height": [2.5, 10]}, "catalog_draw.height", "multiple of the resolution"),
    ({"side": [4, 26]}, "catalog_draw.side", "26"),
    ({"side": [0, 13]}, "catalog_draw.side", "above 0"),
    ({"height": [2, 21]}, "catalog_draw.height", "21"),
    ({"height": [-2, 10]}, "catalog_draw.height", "above 0"),
    ({"types": [2.0, 6]}, "catalog_draw.types", "whole numbers"),
    ({"types": [2, 6.5]}, "catalog_draw.types", "whole numbers"),
    ({"types": [True, 6]}, "catalog_draw.types", "whole numbers"),
    ({"types": ["2", 6]}, "catalog_draw.types", "whole numbers"),
    ({"types": [0, 6]}, "catalog_draw.types", "whole numbers"),
    ({"types": [2, 51]}, "catalog_draw.types", "whole numbers"),
    ({"types": [6, 2]}, "catalog_draw.types", "whole numbers"),
    ({"fill": [0, 0.5]}, "catalog_draw.fill", "above 0"),
    ({"fill": [0.5, 1.1]}, "catalog_draw.fill", "1.1"),
    ({"fill": [-0.2, 0.5]}, "catalog_draw.fill", "above 0"),
    ({"density": [5, 100]}, "catalog_draw.density", "kg/m^3"),
    ({"density": [100, 30000]}, "catalog_draw.density", "kg/m^3"),
    ({"rigidity": [0.001, 3]}, "catalog_draw.rigidity", "0.001"),
    ({"max_boxes": 0}, "catalog_draw.max_boxes", "integer"),
    ({"max_boxes": 2.5}, "catalog_draw.max_boxes", "integer"),
    ({"fill": 0.5}, "catalog_draw.fill", "[low, high]"),
    ({"side": [4, 8, 13]}, "catalog_draw.side", "[low, high]"),
    ({"types": 3}, "catalog_draw.types", "[low, high]"),
])
def test_a_bad_value_is_refused_naming_its_field(general, changes, field, words):
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(_with(general, **changes))
    message = str(caught.value)
    assert field in message and words in message, message
    assert "\n" not in message


@pytest.mark.parametrize("key", DRAW_KEYS[:-1])
def test_every_range_is_required(general, key):
    with pytest.raises(ScenarioError, match=rf"catalog_draw\.{key}' is missing"):
        parse_scenario(_with(general, **{key: None}))


def test_max_boxes_defaults_to_60(general):
    assert parse_scenario(_with(general, max_boxes=None)).catalog_draw.max_boxes == 60


def test_the_block_must_be_a_mapping(general):
    data = copy.deepcopy(general.to_dict())
    data["catalog_draw"] = [1, 2]
    with pytest.raises(ScenarioError, match="catalog_draw"):
        parse_scenario(data)


def test_side_is_bounded_by_the_narrower_side_of_the_pallet():
    with pytest.raises(ScenarioError, match=r"catalog_draw\.side"):
        parse_catalog_draw({**DRAW, "side": [4, 13]}, (25.0, 12.0, 20.0), 1.0)
    assert parse_catalog_draw({**DRAW, "side": [4, 12]}, (25.0, 12.0, 20.0), 1.0).side == (4, 12)


def test_sizes_are_checked_against_the_scenario_resolution():
    assert parse_catalog_draw({**DRAW, "side": [4, 12], "height": [2, 10]}, PALLET, 2.0).side == (4, 12)
    with pytest.raises(ScenarioError, match=r"catalog_draw\.side.*resolution 2"):
        parse_catalog_draw({**DRAW, "side": [4, 13]}, PALLET, 2.0)
    with pytest.raises(ScenarioError, match=r"catalog_draw\.height.*resolution 0.5"):
        parse_catalog_draw({**DRAW, "height": [2.25, 10]}, PALLET, 0.5)


def test_fill_of_one_and_equal_bounds_are_accepted():
    draw = parse_catalog_draw({**DRAW, "fill": [1, 1], "types": [3, 3], "height": [4, 4]}, PALLET, 1.0)
    assert draw.fill == (1, 1) and draw.types == (3, 3) and draw.height == (4, 4)


# ---- drawing ---------------------------------------------------------------------------------------------------
def _check_catalog(draw: CatalogDraw, catalog) -> None:
    assert catalog, "an empty catalog"
    boxes = [box for box, _ in catalog]
    assert len(set(boxes)) == len(boxes), "a type drawn twice"
    assert 1 <= len(boxes) <= draw.types[1]
    counts = [count for _, count in catalog]
    assert all(isinstance(c, int) and c >= 1 for c in counts), counts  # every type at least once
    assert sum(counts) <= max(draw.max_boxes, len(boxes))
    for box in boxes:
        assert isinstance(box, Box)
        length, width, height = box.size
        for value, (low, high) in ((length, draw.side), (width, draw.side), (height, draw.height)):
            assert low <= value <= high, box
            cells = value / draw.resolution
            assert abs(cells - round(cells)) < 1e-9, box  # on the grid
        assert draw.density[0] - 0.05 <= box.density <= draw.density[1] + 0.05, box  # rounded to 0.1
        assert draw.rigidity[0] - 0.005 <= box.rigidity <= draw.rigidity[1] + 0.005, box  # rounded to 0.01
    volume = sum(box.volume * count for box, count in catalog)
    if any(count > 1 for count in counts):  # more than one box of a type: only added while under the fill
        assert volume <= draw.fill[1] * draw.pallet_volume + 1e-9, (volume, draw.pallet_volume)


@pytest.mark.parametrize("seed", range(40))
def test_draws_stay_inside_the_ranges(general, seed):
    draw = general.catalog_draw
    _check_catalog(draw, draw.draw(np.random.default_rng(seed)))


def test_draws_cover_the_type_range_and_fill_their_share(general):
    draw = general.catalog_draw
    catalogs = [draw.draw(np.random.default_rng(seed)) for seed in range(200)]
    kinds = {len(c) for c in catalogs}
    assert min(kinds) == 2 and max(kinds) == 6  # both ends of types [2, 6] are drawn
    for catalog in catalogs:  # a catalog stops short of its share only by less than its biggest box
        volume = sum(box.volume * count for box, count in catalog)
        biggest = max(box.volume for box, _ in catalog)
        total = sum(count for _, count in catalog)
        assert total == draw.max_boxes or volume + biggest > draw.fill[0] * draw.pallet_volume
    densities = [box.density for c in catalogs for box, _ in c]
    assert np.median(densities) < 1500  # log-uniform over 100..5000: median ~ 707 (a uniform one: 2550)


def test_a_box_limit_caps_the_count():
    draw = parse_catalog_draw({**DRAW, "side": [4, 5], "height": [2, 3], "max_boxes": 7}, PALLET, 1.0)
    for seed in range(20):
        catalog = draw.draw(np.random.default_rng(seed))
        _check_catalog(draw, catalog)
        assert sum(count for _, count in catalog) == 7  # small boxes: the limit, not the fill, ends the draw


def test_a_box_limit_below_the_most_types_is_refused():
    with pytest.raises(ScenarioError, match="catalog_draw.max_boxes.*below the most types"):
        parse_catalog_draw({**DRAW, "types": [2, 5], "max_boxes": 3}, PALLET, 1.0)


def test_a_type_drawn_twice_is_drawn_again():
    # one size, one rigidity, a narrow density range: duplicates are likely, yet every type is distinct
    draw = parse_catalog_draw({**DRAW, "types": [4, 4], "side": [4, 4], "height": [2, 2], "density": [500, 500.3],
                               "rigidity": [1, 1]}, PALLET, 1.0)
    for seed in range(5):
        catalog = draw.draw(np.random.default_rng(seed))
        assert len(catalog) == 4  # without redraws: all four distinct in 9 % of catalogs


def test_the_same_seed_draws_the_same_catalog(general):
    draw = general.catalog_draw
    first, again = (draw.draw(np.random.default_rng(123)) for _ in range(2))
    assert first == again
    others = {draw.draw(np.random.default_rng(seed)) for seed in range(10)}
    assert len(others) == 10


def test_drawn_scenario_keeps_everything_but_the_catalog(general):
    rng = np.random.default_rng(5)
    episode = general.drawn(rng)
    expected = general.catalog_draw.draw(np.random.default_rng(5))
    assert episode.catalog == expected
    assert episode.catalog_draw is None and episode.box_friction == ()
    assert len(episode.boxes) == sum(count for _, count in expected)
    for name in ("pallet_size", "max_height", "resolution", "buffer_size", "orientations", "noise", "thresholds",
                 "crush", "friction", "empty_slot_penalty", "transport_k"):
        assert getattr(episode, name) == getattr(general, name), name
    assert general.catalog_draw is not None and general.catalog != episode.catalog  # the source is untouched
    assert episode.drawn(rng) is episode  # a drawn scenario draws no more


def test_without_catalog_draw_drawn_is_the_scenario_and_uses_no_randomness(paper):
    assert paper.catalog_draw is None and "catalog_draw" not in paper.to_dict()
    rng = np.random.default_rng(9)
    assert paper.drawn(rng) is paper
    assert rng.bit_generator.state == np.random.default_rng(9).bit_generator.state


def test_to_dict_round_trip(general):
    data = general.to_dict()
    assert data["catalog_draw"] == {**DRAW, "side": [4.0, 13.0], "height": [2.0, 10.0],
                                    "density": [100.0, 5000.0], "rigidity": [0.5, 3.0]}
    again = parse_scenario(copy.deepcopy(data))
    assert again.catalog_draw == general.catalog_draw
    assert again.to_dict() == data
    assert again.drawn(np.random.default_rng(4)).catalog == general.drawn(np.random.default_rng(4)).catalog


def test_a_drawn_episode_scenario_round_trips_as_a_fixed_catalog(general):
    episode = general.drawn(np.random.default_rng(2))
    data = episode.to_dict()
    assert "catalog_draw" not in data
    again = parse_scenario(copy.deepcopy(data))
    assert again.catalog == episode.catalog and again.catalog_draw is None
    assert math.isclose(sum(b.volume for b in again.boxes), sum(b.volume for b in episode.boxes))


def test_a_draw_heavier_or_harder_than_the_reference_catalog_is_refused():
    """Drawn boxes are read on the reference catalog's largest values: a range above them would put readings
    past 1 (and out of the env's observation space)."""
    for key, high in (("density", 20000), ("rigidity", 10)):
        data = load_scenario("general").to_dict()
        data["catalog_draw"][key][1] = high
        with pytest.raises(ScenarioError, match=f"catalog_draw.{key}.*largest {key} of 'boxes'"):
            parse_scenario(data)


def test_a_plan_of_a_drawn_episode_is_that_catalog_with_no_draw_left(general):
    from pallet_suite.plan import PlanStep
    from pallet_suite.planners.plan_replay import plan_boxes

    box = general.drawn(np.random.default_rng(0)).box_types[0]
    replayed = plan_boxes(general, [PlanStep(box, (0, 0), 0), PlanStep(box, (0, 0), 0)])
    assert replayed.catalog == ((box, 2),) and replayed.catalog_draw is None


def test_random_play_states_of_a_drawn_scenario_each_have_a_catalog_of_their_own(general):
    from pallet_suite.labelling.states import iter_mid_episode_queries

    queries = list(iter_mid_episode_queries(general, 3, seed=0))
    catalogs = [q.state.scenario.catalog for q in queries]
    assert len(set(catalogs)) == 3 and all(q.state.scenario.catalog_draw is None for q in queries)
    for query in queries:
        assert query.box in query.state.scenario.box_types
        assert all(p.box in query.state.scenario.box_types for p in query.state.placed)
