"""Headless replay of robosuite hdf5 demos (robosuite's own playback script needs a window).

robosuite's stock `robosuite/scripts/playback_demonstrations_from_hdf5.py` also plays these files
with a window, after `import pallet_suite` (which registers the Palletize task with robosuite).

`states` mode sets every recorded state in turn; `actions` mode restores the first state and
steps the env with the recorded actions, comparing each resulting state with the recorded one.
"""
from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from pallet_suite.arm.deploy import VideoRecorder, VideoSettings
from pallet_suite.arm.quiet import import_robosuite
from pallet_suite.errors import PalletError
from pallet_suite.json_files import parse_json


def _check_model(path: Path, name: str, model: object) -> None:
    """PalletError unless a demo's model_file is MJCF text: XML whose root is <mujoco> (robosuite's editor and
    MuJoCo would fail on anything else with a parser's traceback)."""
    if not isinstance(model, (str, bytes)):
        raise PalletError(f"{path}: {name}'s model_file must be MJCF text, got {type(model).__name__}")
    try:
        root = ElementTree.fromstring(model)
    except ElementTree.ParseError as exc:
        raise PalletError(f"{path}: {name}'s model_file is not valid XML ({exc})") from None
    if root.tag != "mujoco":
        raise PalletError(f"{path}: {name}'s model_file is not an MJCF model (root <{root.tag}>, expected <mujoco>)")


def _check_demo_file(path: Path, f) -> tuple[dict, list[str]]:
    """(env_info, demo names in order) of an open demo file; PalletError naming what robosuite's layout lacks."""
    import h5py

    data = f.get("data")
    if not isinstance(data, h5py.Group) or "env" not in data.attrs:
        raise PalletError(f"{path}: not a robosuite demo file (no data group with an env attribute)")
    if "env_info" not in data.attrs:
        raise PalletError(f"{path}: data has no env_info attribute (the JSON that rebuilds the env)")
    text = data.attrs["env_info"]
    if not isinstance(text, (str, bytes)):
        raise PalletError(f"{path}: env_info must be JSON text, got {type(text).__name__}")
    info = parse_json(text, PalletError, f"{path}: env_info")
    if not isinstance(info, dict):
        raise PalletError(f"{path}: env_info must be a JSON object, got {type(info).__name__}")
    names = [k for k in data.keys() if k.startswith("demo_") and k[5:].isdigit()]
    if not names:
        raise PalletError(f"{path}: holds no demos (robosuite saves only episodes that end with every box placed)")
    for name in names:
        group = data[name]
        missing = [k for k in ("states", "actions") if not isinstance(group.get(k), h5py.Dataset)]
        missing += ["model_file"] if "model_file" not in group.attrs else []
        if missing:
            raise PalletError(f"{path}: {name} has no {' or '.join(missing)}")
        if len(group["states"]) == 0:
            raise PalletError(f"{path}: {name} has no recorded states")
        _check_model(path, name, group.attrs["model_file"])
    return info, sorted(names, key=lambda k: int(k[5:]))


def replay_demo(path: str | Path, mode: str = "actions", video: str | None = None,
                video_settings: VideoSettings = VideoSettings(), progress: bool = False,
                verbose: bool = False) -> dict:
    """Replay every demo in `path`; per demo the largest |replayed - recorded| state difference.

    video_settings: camera, size and fps of `video`; progress: a bar over the recorded steps;
    verbose: robosuite's own logs.
    """
    if mode not in ("states", "actions"):
        raise PalletError(f"mode must be 'states' or 'actions', got {mode!r}")
    path = Path(path)
    if not path.is_file():
        raise PalletError(f"demo file not found: {path}")
    import h5py
    from tqdm import tqdm

    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise PalletError(f"{path}: not an hdf5 file ({exc})") from None
    with handle as f:
        info, names = _check_demo_file(path, f)
        robosuite = import_robosuite(verbose)
        env = robosuite.make(f["data"].attrs["env"], **info, has_offscreen_renderer=video is not None,
                             use_camera_obs=False)
        recorder = VideoRecorder(env, video, video_settings) if video is not None else None
        bar = tqdm(total=sum(len(f["data"][n]["actions"]) for n in names), desc="replay", unit="step",
                   disable=not progress, leave=False)
        demos = []
        for name in names:
            group = f["data"][name]
            states, actions = np.array(group["states"]), np.array(group["actions"])
            env.reset()
            env.reset_from_xml_string(env.edit_model_xml(group.attrs["model_file"]))
            env.sim.reset()
            env.sim.set_state_from_flattened(states[0])
            env.sim.forward()
            worst = 0.0
            if mode == "states":
                for state in states:
                    env.sim.set_state_from_flattened(state)
                    env.sim.forward()
                    if recorder is not None:
                        recorder()
                    bar.update(1)
            else:
                for j, action in enumerate(actions):
                    env.step(action)
                    if recorder is not None:
                        recorder()
                    bar.update(1)
                    if j + 1 < len(states):
                        worst = max(worst, float(np.abs(env.sim.get_state().flatten() - states[j + 1]).max()))
            demos.append({"demo": name, "steps": int(len(actions)), "max_state_error": worst})
        bar.close()
        if recorder is not None:
            recorder.close()
        env.close()
    return {"file": str(path), "mode": mode, "demos": demos,
            "max_state_error": max((d["max_state_error"] for d in demos), default=0.0), "video": video}
