"""`pallet label-audit`: the label studies of `pallet_suite.labelling.validation`, from the command line."""
import json

from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.labelling.validation import study

ARGS = ["label-audit", "--preset", "quick", "--states", "2", "--cells-per-map", "2", "--seed", "3"]


def test_label_audit_json_is_the_study(quick):
    result = CliRunner().invoke(main, [*ARGS, "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == json.loads(json.dumps(study(quick, 2, seed=3, cells_per_map=2)))


def test_label_audit_text_names_both_studies():
    result = CliRunner().invoke(main, ARGS)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert [line.split()[1] for line in lines[:4]] == ["floor", "low_support", "crushed", "stands"]
    assert lines[4].startswith("heuristic vs physics: IoU ")


def test_the_study_reports_progress_per_stage(quick):
    seen = []

    def progress(items, stage, total):
        for item in items:
            seen.append((stage, total))
            yield item

    study(quick, 2, seed=3, cells_per_map=1, progress=progress)
    assert seen == [("random play", 2)] * 2 + [("shortcut cells", 2)] * 2 + [("physics labels", 2)] * 2
