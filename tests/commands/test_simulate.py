import json

import pytest
from click.testing import CliRunner

from pallet_suite.cli import main


def run(*args):
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.output, result.stderr if hasattr(result, "stderr") else ""


def write_plan(tmp_path, data, name="plan.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


HARD = {"size": [6, 6, 6], "density": 5000, "rigidity": 3}
SOFT = {"size": [6, 6, 6], "density": 500, "rigidity": 0.5}


def test_bundled_example_is_stable_and_renders(tmp_path):
    picture = tmp_path / "pallet.png"
    code, out, _ = run("simulate", "assets/plans/example.json", "--json", "--render", str(picture))
    assert code == 0, out
    report = json.loads(out)
    assert report["stable"] is True and report["first_unstable"] is None
    assert len(report["steps"]) == 30 and report["utilization"] == pytest.approx(6336 / 12500)
    assert {"index", "stable", "z", "drift", "tilt_deg", "sink"} <= set(report["steps"][0])
    assert picture.stat().st_size > 10_000


def test_hard_on_soft_reports_the_first_unstable_step():
    code, out, _ = run("simulate", "assets/plans/hard_on_soft.json", "--json", "--noise-seed", "3")
    report = json.loads(out)
    assert code == 1 and report["stable"] is False and report["first_unstable"] == 1
    assert report["steps"][1]["sink"] > 0.5


def test_render_of_a_collapse_names_the_verdict_in_a_box_on_the_picture(tmp_path):
    import imageio.v3 as iio
    import numpy as np

    from pallet_suite.render import ENDED_RGBA

    picture = tmp_path / "collapse.png"
    code, out, _ = run("simulate", "assets/plans/hard_on_soft.json", "--noise-seed", "3", "--render", str(picture))
    assert code == 1, out
    image = iio.imread(picture)[:, :, :3].astype(int)
    magenta = np.abs(image - np.array(ENDED_RGBA[:3]) * 255).sum(axis=2) < 60
    # The verdict's text box (its border in the ended colour) sits at the picture's left edge, away from the pile.
    assert magenta[:, :40].sum() > 50


@pytest.mark.parametrize("content, message", [
    ("{not json", "not valid JSON"),
    ({"preset": "mars", "placements": []}, "unknown preset 'mars'"),
    ({"preset": "paper", "placements": [{"box": {"size": [-6, 6, 6], "density": 500, "rigidity": 0.5},
                                         "cell": [0, 0], "orientation": 0}]}, "positive"),
    ({"preset": "paper", "placements": [{"box": {"size": [6, 6, 6], "density": float("nan"), "rigidity": 0.5},
                                         "cell": [0, 0], "orientation": 0}]}, "finite"),
    ({"preset": "paper", "placements": [{"box": {"size": [30, 6, 6], "density": 500, "rigidity": 0.5},
                                         "cell": [0, 0], "orientation": 0}]}, "larger than the pallet"),
    ({"preset": "paper", "placements": [{"box": HARD, "cell": [22, 0], "orientation": 0}]}, "off the"),
    ({"preset": "paper", "placements": [{"box": HARD, "cell": [0, 0], "orientation": 0}] * 4}, "height limit"),
    ({"preset": "real", "placements": [{"box": HARD, "cell": [0, 0], "orientation": 3}]}, "not allowed"),
])
def test_bad_plans_give_one_line_and_exit_2(tmp_path, content, message):
    if isinstance(content, dict):
        content = json.dumps(content).replace("NaN", "NaN")
    code, out, err = run("simulate", write_plan(tmp_path, content))
    assert code == 2
    lines = [line for line in (err or out).splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], lines
    assert "Traceback" not in out


def test_missing_plan_file():
    code, out, err = run("simulate", "/no/such/plan.json")
    assert code == 2 and "not found" in (err or out)


def test_text_report_gives_every_figure_its_unit_and_the_limits():
    code, out, _ = run("simulate", "hard_on_soft")
    assert code == 1, out  # ran fine, the plan collapses
    lines = out.splitlines()
    assert lines[0] == "limits per box: drift 0.75 in, tilt 8 deg, sink 0.5 in"
    assert lines[1].startswith("#0 ") and "z=  0.00 in" in lines[1] and "drift=0.000 in" in lines[1]
    assert "tilt= 0.00 deg" in lines[1] and lines[1].endswith(" ok")
    assert "sink=0.7" in lines[2] and lines[2].endswith("UNSTABLE (sink over its limit)")
