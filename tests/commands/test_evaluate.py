import json

from click.testing import CliRunner
from PIL import Image

from pallet_suite.cli import main
from pallet_suite.evaluation import TABLE_KEYS


def test_eval_json_has_the_table_keys():
    result = CliRunner().invoke(main, ["eval", "--planner", "greedy", "--preset", "quick", "--episodes", "3",
                                       "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    for key in TABLE_KEYS:
        assert key in out
    assert out["episodes"] == 3 and 0 < out["space_utilization"] <= 1
    assert len(out["success_rate_ci95"]) == 2


def test_eval_table_and_render(tmp_path):
    gif = tmp_path / "episode.gif"
    result = CliRunner().invoke(main, ["eval", "--planner", "dbl", "--preset", "quick", "--episodes", "2",
                                       "--workers", "1", "--render", str(gif)])
    assert result.exit_code == 0, result.output
    assert "space_utilization" in result.output and "95%" in result.output
    with Image.open(gif) as image:
        assert image.n_frames >= 2


def test_eval_bad_input_is_one_line_and_exit_2():
    runner = CliRunner()
    for args in (["--planner", "nope"], ["--planner", "dbl", "--mask", "nope"], ["--preset", "nope"],
                 ["--planner", "dbl", "--checkpoint", "/no/such/dir"]):
        result = runner.invoke(main, ["eval", "--episodes", "1", *args])
        assert result.exit_code == 2, (args, result.output)
        assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output


def test_bundled_checkpoint_evaluates_with_its_own_learned_mask_in_parallel():
    """A trained planner is judged with its run's mask weights, and torch survives the worker pool."""
    import subprocess
    import sys

    def table(workers):
        out = subprocess.run([sys.executable, "-m", "pallet_suite.cli", "eval", "--checkpoint", "assets/checkpoints/real",
                              "--preset", "real", "--episodes", "4", "--workers", str(workers), "--json"],
                             capture_output=True, text=True, timeout=240, check=True).stdout
        return json.loads(out)

    serial, parallel = table(1), table(2)
    assert serial == parallel
    # past the floor layer (four 12 x 12 x 8 boxes fill at most 0.4): the learned mask allows the second
    assert serial["infeasible_rate"] < 1.0 and serial["space_utilization"] > 0.5
