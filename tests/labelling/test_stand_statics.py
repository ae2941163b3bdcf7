"""The stand shortcut: a draw whose box rests, centre well inside, on supports that cannot move is stable
without simulation (`pallet_suite.physics.statics`); the labels are those of simulating it."""
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import LabelConfig, Labeller
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.scenario import load_scenario

SIMULATED = LabelConfig(stand_statics=False)


@pytest.mark.parametrize("preset,seed", [("paper", 9), ("holdout_soft_heavy", 29)])
def test_stand_statics_give_the_labels_of_simulating_every_draw(preset, seed):
    scenario = load_scenario(preset=preset)
    fast, simulated = Labeller.for_scenario(scenario), Labeller.for_scenario(scenario, SIMULATED)
    stood = 0
    for q in mid_episode_queries(scenario, 2, seed=seed):
        a = fast.label(q.state, q.box, q.orientation, q.seed)
        b = simulated.label(q.state, q.box, q.orientation, q.seed)
        assert (a.feasible == b.feasible).all() and (a.labelled == b.labelled).all()
        assert not (a.simulated & ~b.simulated).any() and a.sims == int(a.simulated.sum())
        stood += int((b.simulated & ~a.simulated).sum())
        assert b.feasible[b.simulated & ~a.simulated].all()  # the shortcut only ever says stable
    assert stood >= 20  # the shortcut decided cells


def test_majority_draws_mix_statics_and_physics_as_simulating_them_all(paper):
    q = mid_episode_queries(paper, 1, seed=9)[0]
    config = LabelConfig(draws=3, rule="majority")
    a = Labeller.for_scenario(paper, config).label(q.state, q.box, q.orientation, q.seed)
    b = Labeller.for_scenario(paper, LabelConfig(draws=3, rule="majority", stand_statics=False)).label(
        q.state, q.box, q.orientation, q.seed)
    assert (a.feasible == b.feasible).all() and a.sims < b.sims


def test_stand_statics_must_be_a_bool():
    with pytest.raises(PalletError, match="stand_statics"):
        LabelConfig(stand_statics="yes")

