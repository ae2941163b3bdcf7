"""The built wheel works outside the checkout: assets ship as package data, the core needs no extras.

The wheel is built from a copy of the sources and installed (not editable) into a fresh venv. So
that nothing is downloaded, the venv reads third-party packages from this interpreter's
site-packages through a .pth line, which comes after the venv's own site-packages (the wheel's
`pallet_suite` wins; the editable install's import hook there is a plain module and stays
inactive). A start-up hook hides packages (PALLET_HIDE) to stand in for an install without extras.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SOURCES = ("setup.py", "setup.cfg", "pyproject.toml", "MANIFEST.in", "README.md", "pallet_suite", "train",
           "hardware", "assets")
# What the extras bring ([train], [robosuite], [hardware]): the core must plan and simulate without it.
EXTRAS = ("torch", "stable_baselines3", "sb3_contrib", "tensorboard", "robosuite", "h5py", "cv2", "can", "canopen")
# Imported at the venv's start-up (from a .pth line): packages named in PALLET_HIDE cannot be imported.
HIDER = """import os, sys

HIDDEN = set(filter(None, os.environ.get("PALLET_HIDE", "").split(",")))


class Hide:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name.partition(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r} (hidden by the test)", name=name)


sys.meta_path.insert(0, Hide)
"""


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory) -> Path:
    """A fresh venv holding the wheel built from this checkout."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in SOURCES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, src / name, ignore=ignore)
        else:
            shutil.copy2(source, src / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(root / "dist"), str(src)], check=True, cwd=root)
    wheel = next((root / "dist").glob("pallet_suite-*.whl"))
    env = root / "venv"
    venv.create(env, with_pip=False)
    python = env / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheel)],
                   check=True, cwd=root)
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          check=True, capture_output=True, text=True).stdout.strip()
    (Path(site) / "pallet_test_hide.py").write_text(HIDER)
    (Path(site) / "zz_reuse_test_site.pth").write_text(sysconfig.get_path("purelib") + "\nimport pallet_test_hide\n")
    return env


def _run(env: Path, *command: str, hide: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    environ["PALLET_HIDE"] = ",".join(hide)
    done = subprocess.run([str(env / "bin" / command[0]), *command[1:]], capture_output=True, text=True,
                          cwd=env.parent, env=environ, timeout=120)
    assert done.returncode == 0, done.stderr
    return done


def test_wheel_ships_assets_and_simulates_without_extras(wheel_venv):
    probe = ("import json, sys, pallet_suite; from pallet_suite.resources import ASSETS_DIR, asset; "
             "from pallet_suite.scenario import load_scenario, preset_names; "
             "print(json.dumps({'package': pallet_suite.__file__, 'assets': str(ASSETS_DIR), "
             "'presets': preset_names(), 'grid': load_scenario(preset='paper').grid_shape, "
             "'plan': str(asset('plans', 'example.json')), 'can': asset('can', 'cia402_drive.eds').is_file(), "
             "'checkpoint': asset('checkpoints', 'paper', 'config.json').is_file()}))")
    found = json.loads(_run(wheel_venv, "python", "-c", probe, hide=EXTRAS).stdout)
    assert Path(found["package"]).is_relative_to(wheel_venv) and Path(found["assets"]).is_relative_to(wheel_venv)
    assert {"paper", "quick", "real"} <= set(found["presets"]) and found["grid"] == [25, 25, 20]
    assert found["can"] and found["checkpoint"]
    result = json.loads(_run(wheel_venv, "pallet", "simulate", found["plan"], "--json", hide=EXTRAS).stdout)
    assert result["stable"] is True and result["steps"]


def test_wheel_takes_bundled_assets_by_name_outside_the_checkout(wheel_venv):
    listed = json.loads(_run(wheel_venv, "pallet", "assets", "--json", hide=EXTRAS).stdout)
    paths = [Path(entry["path"]) for entries in listed.values() for entry in entries]
    assert paths and all(path.is_relative_to(wheel_venv) and path.exists() for path in paths)
    result = json.loads(_run(wheel_venv, "pallet", "simulate", "example", "--json", hide=EXTRAS).stdout)
    assert result["stable"] is True


def test_wheel_registers_the_robosuite_task(wheel_venv):
    make = ("import inspect, pallet_suite, robosuite; env = robosuite.make('Palletize', robots='UR5e'); "
            "print(inspect.getfile(type(env)))")
    task_file = _run(wheel_venv, "python", "-c", make).stdout.splitlines()[-1]
    assert Path(task_file).is_relative_to(wheel_venv)


# The README's snippet, run in fresh interpreters after each way a program may meet robosuite first.
README_SNIPPET = """
import gymnasium, pallet_suite
env = gymnasium.make("pallet_suite/Palletize-v0", preset="paper", mask="heuristic")
import robosuite
arm = robosuite.make("Palletize", robots="UR5e")
print(type(arm).__name__)
"""
PRELUDES = {
    # find_spec asks the import hook without loading robosuite (pallet_suite/motion/arm_model.py does this).
    "find_spec": "import importlib.util\nimportlib.util.find_spec('robosuite')\nimport pallet_suite\n"
                 "importlib.util.find_spec('robosuite')\n",
    "robosuite_first": "import robosuite\n",
    # one of the task's own models loads robosuite, which must not import the half-loaded models back
    "task_models_first": "import pallet_suite.arm.models\n",
    "pallet_suite_first": "",
}


@pytest.mark.parametrize("prelude", sorted(PRELUDES))
def test_robosuite_registration_survives_any_import_order(prelude):
    done = subprocess.run([sys.executable, "-c", PRELUDES[prelude] + README_SNIPPET], capture_output=True,
                          text=True, cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "Palletize"


def test_wheel_runs_readme_commands_by_bundled_name_without_warnings(wheel_venv):
    """README commands that name bundled assets (a checkpoint, a preset, a plan), run from the installed
    wheel outside the checkout with every extra: a result and nothing on stderr."""
    evaluated = _run(wheel_venv, "pallet", "eval", "--checkpoint", "real", "--verify", "0", "--preset", "real",
                     "--episodes", "1", "--seed", "100", "--workers", "1", "--json")
    assert json.loads(evaluated.stdout)["complete"] == 1 and evaluated.stderr == ""
    transported = _run(wheel_venv, "pallet", "transport", "example", "--k", "0.5", "--axis", "x", "--json")
    assert "passed" in json.loads(transported.stdout) and transported.stderr == ""
