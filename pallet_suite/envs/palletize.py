"""The teleport palletizing environment: boxes are dropped onto the pallet and judged by MuJoCo.

Observation (all float32 in [0, 1]):
  pallet: (2, L, W, H) voxel grid, channel 0 density / the catalog's largest density, channel 1
          rigidity / the catalog's largest rigidity; 0 = empty voxel.
  buffer: (N, 5) rows (length, width, height) / the pallet's largest dimension, density and
          rigidity scaled as above. An empty slot is an all-zero row (real boxes have positive
          sizes, so it is unambiguous).
Action: MultiDiscrete([N, O, L, W]) = (buffer slot, index into `scenario.orientations`, x, y).
Scenario: `preset=` a bundled name or `scenario=` a Scenario, mapping or file, not both; neither is the
`paper` preset (`pallet_suite.scenario.resolve_scenario`, the rule of every entry point).

A step asks the mask provider for the box's L x W feasible map, moves (x, y) to the nearest
feasible cell (ties broken with the env's seeded RNG) — with a scenario that names an arm (`real`),
the nearest feasible cell that arm can carry the box to without touching the pile
(`pallet_suite.motion.reach`; `info["unreachable_skipped"]` counts the nearer ones it could not) —
drops the box there and lets the stability
oracle judge it. Placements are executed exactly unless the scenario sets `execution_noise` or
`execution_noise=True` is passed (then each drop gets that noise, limited by the neighbours as a
robot's placement is; see `pallet_suite.physics.world.release_pose`). Reward is
stable * V_box / V_pallet. Choosing an empty slot earns `empty_slot_penalty` (the scenario's, -1 in
the presets) and, only with `end_on_empty_slot=True`, ends the episode with reason "empty_slot".
Episodes end with "infeasible" (no feasible cell), "unstable" (the oracle's verdict) or "success"
(every box placed), and are truncated after `max_steps` steps (default: 2 x the number of boxes). With
a scenario that names a transport test (`transport: {k: ...}`) every box placed is a success only if
the finished pile passes it (`pallet_suite.physics.transport.pallet_verdict`); otherwise the episode
ends "transport_unsafe" and its last box earns nothing, as an unstable one does. (Taking back what the
whole pallet earned instead taught PPO to end pallets early: an incomplete pallet kept its reward, and
in 15,000 steps the share of pallets that ended infeasible rose from 0.06 to 0.41.) That last step's
info carries the verdict as `transport`.

Rendering: `render_mode="rgb_array"` makes `render()` return the pile as an H x W x 3 uint8 picture
(`render_size`, MuJoCo's offscreen render in the shared colours of `pallet_suite.render`, or a
matplotlib drawing where no GL context can be made); `"human"` shows it in a matplotlib window after
every reset and step. The window opens at the first render, as in gymnasium's MuJoCo envs, so
building the env needs no display (gymnasium's `check_env` builds it in every mode); where there is
none, that first render warns once and nothing is shown.
`action_masks()` gives sb3-contrib's MaskablePPO its MultiDiscrete mask: per-head marginals of the
feasible maps (see `marginal_action_mask`), so a sampled action can still combine allowed values
into a disallowed placement; the env then projects it onto the nearest feasible cell.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pallet_suite.boxes import Box, BoxSequence
from pallet_suite.envs.projection import nearest_allowed, nearest_feasible
from pallet_suite.errors import PalletError
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.registry import make_mask
from pallet_suite.motion.reach import ArmReach
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle, Verdict, commit
from pallet_suite.physics.transport import TRANSPORT_UNSAFE, pallet_verdict
from pallet_suite.planners.base import PlanningState
from pallet_suite.render import HEIGHT, WIDTH, draw_pallet, render_mujoco
from pallet_suite.scenario import Scenario, resolve_scenario

CHOICES = ("policy", "random")
RENDER_FPS = 4
# matplotlib GUI backends tried, in order, for render_mode="human".
GUI_BACKENDS = ("macosx", "qtagg", "gtk4agg", "gtk3agg", "tkagg", "wxagg")


def marginal_action_mask(maps: np.ndarray) -> np.ndarray:
    """MaskablePPO's flat MultiDiscrete mask from feasible maps bool[N, O, L, W] (empty slots all False).

    The four heads are sampled independently, so each head's mask is the marginal: a slot, an
    orientation, a row x or a column y is allowed if some feasible (slot, orientation, x, y) uses it.
    With no feasible placement at all every action is allowed (the episode then ends infeasible).
    """
    n, o, length, width = maps.shape
    if not maps.any():
        return np.ones(n + o + length + width, dtype=bool)
    return np.concatenate([maps.any(axis=(1, 2, 3)), maps.any(axis=(0, 2, 3)), maps.any(axis=(0, 1, 3)),
                           maps.any(axis=(0, 1, 2))])


def pallet_frame(state: PalletState, size: tuple[int, int]) -> np.ndarray:
    """uint8[height, width, 3] picture of the pile: MuJoCo's offscreen render, or where no GL context
    can be made (no EGL / OSMesa), a matplotlib drawing of the grid in the same colours."""
    try:
        return render_mujoco(state, width=size[0], height=size[1])
    except Exception:  # no GL context on this machine: draw it instead
        return _drawn_frame(state, size)


def _drawn_frame(state: PalletState, size: tuple[int, int]) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    canvas = FigureCanvasAgg(figure)
    draw_pallet(figure.add_axes((0.0, 0.0, 1.0, 0.94), projection="3d"), state, ticks=False, fontsize=8)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def gui_backend() -> str:
    """The first matplotlib GUI backend that loads here; PalletError where there is no display."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise PalletError("render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                          "use render_mode='rgb_array' for pictures")
    import matplotlib.pyplot as plt

    for name in GUI_BACKENDS:
        try:
            plt.switch_backend(name)
        except ImportError:
            continue
        return name
    raise PalletError(f"render_mode='human' needs a matplotlib GUI backend ({', '.join(GUI_BACKENDS)}); "
                      "none loads here (install tkinter or PyQt), or use render_mode='rgb_array'")


class PalletWindow:
    """A matplotlib window that shows the env's frames at `fps` (render_mode="human")."""

    def __init__(self, fps: float) -> None:
        self.backend, self.fps, self._image = gui_backend(), fps, None

    def show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._image is None:
            figure = plt.figure(figsize=(frame.shape[1] / 100, frame.shape[0] / 100), dpi=100)
            axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
            axes.set_axis_off()
            self._image = axes.imshow(frame)
        else:
            self._image.set_data(frame)
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._image is not None:
            import matplotlib.pyplot as plt

            plt.close(self._image.figure)
            self._image = None


class PalletEnv(gym.Env):
    """Online palletizing with a buffer, a pluggable action mask and a physics stability check."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, preset: str | None = None, scenario: Scenario | Mapping[str, Any] | str | Path | None = None,
                 mask: str | MaskProvider = "none", mask_checkpoint: str | Path | None = None,
                 seed: int | None = None, max_steps: int | None = None,
                 empty_slot_penalty: float | None = None, end_on_empty_slot: bool = False,
                 selection: str = "policy", placement: str = "policy",
                 execution_noise: bool | None = None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (WIDTH, HEIGHT)) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise PalletError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if len(render_size) != 2 or not all(isinstance(v, int) and v > 0 for v in render_size):
            raise PalletError(f"render_size must be (width, height) in positive pixels, got {render_size!r}")
        if selection not in CHOICES or placement not in CHOICES:
            raise PalletError(f"selection and placement must be one of {CHOICES}, got {selection!r}, {placement!r}")
        self.scenario = resolve_scenario(preset, scenario).with_execution_noise(execution_noise)
        sc = self.scenario
        self.mask = mask if isinstance(mask, MaskProvider) else make_mask(mask, sc, mask_checkpoint, seed or 0)
        if max_steps is not None and max_steps < 1:
            raise PalletError(f"max_steps must be positive, got {max_steps}")
        self._max_steps = max_steps
        self.max_steps = max_steps if max_steps is not None else 2 * len(sc.boxes)
        self.episode_scenario = sc
        self.empty_slot_penalty = sc.empty_slot_penalty if empty_slot_penalty is None else float(empty_slot_penalty)
        self.end_on_empty_slot, self.selection, self.placement = end_on_empty_slot, selection, placement
        self.oracle = StabilityOracle(sc)
        # A scenario that names an arm: a placement is feasible only where that arm can carry it out.
        self.reach = ArmReach(sc) if sc.arm is not None else None
        self.refused = 0
        length, width, height = sc.grid_shape
        n = sc.buffer_size
        self.observation_space = spaces.Dict({
            "pallet": spaces.Box(0.0, 1.0, (2, length, width, height), np.float32),
            "buffer": spaces.Box(0.0, 1.0, (n, 5), np.float32),
        })
        self.action_space = spaces.MultiDiscrete([n, len(sc.orientations), length, width])
        types = sc.box_types
        self._voxel_scale = np.array([max(b.density for b in types), max(b.rigidity for b in types)],
                                     np.float32)[:, None, None, None]
        size_scale = max(sc.pallet_size[0], sc.pallet_size[1], sc.max_height)
        self._buffer_scale = np.array([size_scale] * 3 + list(self._voxel_scale.ravel()), np.float32)
        self._seed = seed
        self.state: PalletState | None = None
        self.sequence: BoxSequence | None = None
        self.render_mode, self.render_size = render_mode, (int(render_size[0]), int(render_size[1]))
        self._window: PalletWindow | None = None  # render_mode="human": opened by the first render()
        self._no_window = False  # render_mode="human": the first render() found no display (and warned)

    # ---- gymnasium API ----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        # With `catalog_draw` every episode has a catalog of its own (drawn first, so a seed fixes both).
        self.episode_scenario = self.scenario.drawn(self.np_random)
        self.state = PalletState(self.episode_scenario)
        self.sequence = BoxSequence(self.episode_scenario.boxes, self.scenario.buffer_size, self.np_random)
        self.max_steps = self._max_steps if self._max_steps is not None else 2 * len(self.episode_scenario.boxes)
        self.steps = 0
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(None)

    def step(self, action) -> tuple[dict, float, bool, bool, dict]:
        slot, orientation_index, x, y = (int(a) for a in np.asarray(action).ravel())
        self.steps += 1
        self.refused = 0
        slot = self._select(slot)
        box = self.sequence.buffer[slot]
        if box is None:
            done = self.end_on_empty_slot
            return self._finish(self.empty_slot_penalty, "empty_slot" if done else None, done,
                                slot=slot, chosen=(x, y))
        orientation = self.scenario.orientations[orientation_index]
        feasible = self.placement_mask(slot, orientation_index)
        used = self._place_cell(feasible, (x, y), slot, box, orientation)
        if used is None:
            return self._finish(0.0, "infeasible", True, slot=slot, chosen=(x, y))
        placed = self.state.candidate(box, orientation, *used)
        noise = self.scenario.execution_noise
        verdict = self.oracle.judge(self.state, placed, None if noise.exact else self.np_random, noise)
        if not verdict.stable:
            return self._finish(0.0, "unstable", True, slot=slot, chosen=(x, y), used=used, verdict=verdict)
        commit(self.state, placed, verdict)
        self.sequence.take(slot)
        reward = box.volume / self.scenario.pallet_volume
        done = self.sequence.remaining == 0
        k = self.scenario.transport_k
        transport = pallet_verdict(self.state, k) if done and k is not None else None
        end = None if not done else "success" if transport is None or transport["passed"] else TRANSPORT_UNSAFE
        if end == TRANSPORT_UNSAFE:
            reward = 0.0
        return self._finish(reward, end, done, slot=slot, chosen=(x, y), used=used, verdict=verdict,
                            transport=transport)

    def render(self) -> np.ndarray | None:
        """The pile as uint8[height, width, 3] for "rgb_array"; shown in the window (None) for "human"."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.render_mode == "rgb_array":
            return pallet_frame(self._episode_state("render()"), self.render_size)
        window = self._human_window()
        if window is not None:
            window.show(pallet_frame(self._episode_state("render()"), self.render_size))
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()

    def action_masks(self) -> np.ndarray:
        """bool[N + O + L + W]: the MultiDiscrete mask sb3-contrib's MaskablePPO asks the env for.

        Per-head marginals of `placement_maps()` (MaskablePPO samples the four heads
        independently), so it rules out slots, orientations, rows and columns with no feasible
        placement, not every infeasible combination of them."""
        self._episode_state("action_masks()")
        return marginal_action_mask(self.placement_maps())

    # ---- helpers other code uses -------------------------------------------------------
    def placement_mask(self, slot: int, orientation_index: int) -> np.ndarray:
        """bool[L, W]: cells the mask provider allows for the box in `slot`; all False for an empty slot.

        The provider's map is intersected with the on-pallet, under-height cells, so every allowed
        cell is a valid drop (MaskablePPO and planners can use this directly).
        """
        self._episode_state("placement_mask()")
        box = self.sequence.buffer[slot]
        if box is None:
            return np.zeros(self.scenario.grid_shape[:2], dtype=bool)
        orientation = self.scenario.orientations[orientation_index]
        space = self.state.feasible_space(self.state.extent(box, orientation))
        return np.asarray(self.mask.feasible(self.state, box, orientation), dtype=bool) & space

    def placement_maps(self) -> np.ndarray:
        """bool[N, O, L, W]: `placement_mask` of every slot and orientation index."""
        n, orientations = self.scenario.buffer_size, len(self.scenario.orientations)
        return np.array([[self.placement_mask(slot, index) for index in range(orientations)] for slot in range(n)],
                        dtype=bool).reshape(n, orientations, *self.scenario.grid_shape[:2])

    def planning_state(self) -> PlanningState:
        """The pallet and buffer as a planner sees them, and what the scenario's arm can reach (if it names one)."""
        state = self._episode_state("planning_state()")
        reach = None if self.reach is None else self.reach.predicate(state, self.sequence.buffer)
        return PlanningState(state, self.sequence.buffer, reach)

    # ---- internals ---------------------------------------------------------------------
    def _episode_state(self, called: str) -> PalletState:
        """The episode's pallet; gymnasium's ResetNeeded naming `called` before the first reset()."""
        if self.state is None:
            raise gym.error.ResetNeeded(f"{called} needs an episode: call reset() first")
        return self.state

    def _human_window(self) -> PalletWindow | None:
        """The "human" window, opened on first use; None, warned once, where no display or GUI backend is."""
        if self._window is None and not self._no_window:
            try:
                self._window = PalletWindow(self.metadata["render_fps"])
            except PalletError as exc:
                self._no_window = True
                gym.logger.warn(f"{exc}; this env shows nothing")
        return self._window

    def _select(self, slot: int) -> int:
        if self.selection == "policy":
            return slot
        filled = [i for i, b in enumerate(self.sequence.buffer) if b is not None]
        return int(filled[self.np_random.integers(len(filled))])

    def _place_cell(self, feasible: np.ndarray, chosen: tuple[int, int], slot: int, box: Box,
                    orientation: int) -> tuple[int, int] | None:
        """The cell the box goes to: the feasible cell nearest the chosen one (the paper's projection), or a
        random feasible one (the random-placement ablation); with an arm, the nearest (or a random) one it
        can reach. `self.refused` counts the feasible cells the arm could not reach on the way."""
        if self.placement == "policy":
            if self.reach is None:
                return nearest_feasible(feasible, chosen, self.np_random)
            used, self.refused = nearest_allowed(
                feasible, chosen, self.np_random,
                lambda cell: self.reach.why_not(self.state, box, orientation, cell, slot) is None)
            return used
        cells = np.argwhere(feasible)
        if self.reach is not None:
            cells = cells[self.np_random.permutation(len(cells))]
            for x, y in cells:
                if self.reach.why_not(self.state, box, orientation, (int(x), int(y)), slot) is None:
                    return int(x), int(y)
                self.refused += 1
            return None
        if len(cells) == 0:
            return None
        x, y = cells[self.np_random.integers(len(cells))]
        return int(x), int(y)

    def _finish(self, reward: float, end_reason: str | None, terminated: bool, *, slot: int,
                chosen: tuple[int, int], used: tuple[int, int] | None = None,
                verdict: Verdict | None = None,
                transport: dict | None = None) -> tuple[dict, float, bool, bool, dict]:
        truncated = not terminated and self.steps >= self.max_steps
        if self.render_mode == "human":
            self.render()
        info = self._info(end_reason)
        info.update(slot=slot, chosen_cell=chosen, used_cell=used,
                    verdict=None if verdict is None else verdict.as_dict(), unreachable_skipped=self.refused)
        if transport is not None:
            info["transport"] = transport
        return self._observation(), float(reward), terminated, truncated, info

    def _info(self, end_reason: str | None) -> dict[str, Any]:
        return {"end_reason": end_reason, "utilization": self.state.utilization, "placed": len(self.state.placed)}

    def _observation(self) -> dict[str, np.ndarray]:
        pallet = self.state.voxels / self._voxel_scale
        buffer = np.zeros((self.scenario.buffer_size, 5), np.float32)
        for i, box in enumerate(self.sequence.buffer):
            if box is not None:
                buffer[i] = box.features() / self._buffer_scale
        return {"pallet": pallet.astype(np.float32), "buffer": buffer}

