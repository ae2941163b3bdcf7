"""`pallet states OUT`: unlabelled random-play states in one shard, which `pallet label` labels."""
import numpy as np
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.labelling.dataset import read_records
from pallet_suite.labelling.states import mid_episode_queries


def test_states_writes_the_random_play_queries_and_label_labels_them(tmp_path, quick):
    out = tmp_path / "states.npz"
    result = CliRunner().invoke(main, ["states", str(out), "--preset", "quick", "--states", "3", "--seed", "4"])
    assert result.exit_code == 0, result.output
    assert "wrote 3 states" in result.stdout and "pallet label" in result.stdout
    scenario, records = read_records(out)
    assert scenario.to_dict() == quick.to_dict()
    expected = mid_episode_queries(quick, 3, seed=4)
    assert [r.index for r in records] == [0, 1, 2]
    for record, query in zip(records, expected):
        assert record.label is None
        assert record.query.box == query.box and record.query.orientation == query.orientation
        assert record.query.seed == query.seed
        assert [p.cell for p in record.query.state.placed] == [p.cell for p in query.state.placed]
        assert np.allclose(record.query.state.poses, query.state.poses)
    labelled = CliRunner().invoke(main, ["label", str(out), str(tmp_path / "labels")])
    assert labelled.exit_code == 0 and "labelled 3 maps" in labelled.stdout, labelled.output
    assert all(r.label is not None for r in read_records(tmp_path / "labels")[1])


def test_states_is_documented_in_the_command_list():
    result = CliRunner().invoke(main, ["--help"])
    assert result.exit_code == 0 and "states" in result.stdout and "label-audit" in result.stdout
