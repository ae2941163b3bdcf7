"""Pictures of a pallet: a MuJoCo offscreen render of the settled pile, or a matplotlib drawing without GL.

One visual language for every pallet picture (this render, episode animations, mask maps):
**hue tells rigidity** (soft blue, firm green, hard orange) and **lightness tells density**
(light pale, heavy dark), with a legend naming the box types behind each colour. The box that
ended an episode is drawn in `ENDED_RGBA`, outlined, and named with its verdict against the
scenario's threshold (e.g. "sink 1.9 in > 0.5 in"); when that verdict is a collapse, the pile is
settled to rest first, so the picture shows the collapse after it happened rather than the moment
the threshold was crossed.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.scenario import Scenario

ENDED_RGBA = (0.9, 0.05, 0.55, 1.0)      # magenta: outside the rigidity hues
# Rigidity hues from soft to hard (RGB); rigidity between the scenario's extremes interpolates on a log scale.
RIGIDITY_HUES = np.array([[0.20, 0.50, 0.85], [0.30, 0.70, 0.35], [0.95, 0.55, 0.10]])
LIGHT, DARK = 1.25, 0.6                  # lightness factor of the lightest / heaviest density
WIDTH, HEIGHT = 800, 600                 # MuJoCo render size (px)
PALLET_SLAB, GROUND = "0.62 0.6 0.56 1", "0.85 0.86 0.88 1"   # neutral greys: no box hue is near them
PALLET_SLAB_RGBA = tuple(float(v) for v in PALLET_SLAB.split())
AZIMUTH = -58.0                          # matplotlib view: from the +x, -y corner
LOOK = '<headlight ambient="0.45 0.45 0.45" diffuse="0.55 0.55 0.55" specular="0.05 0.05 0.05"/>'
BOX_INSET_M = 0.0005                     # each drawn box this much smaller on every face: no shared faces
BOX_EDGE, HIGHLIGHT_EDGE = 0.0016, 0.004  # edge capsule radius / the pallet's longer side (at least 2 insets,
                                          # so an edge covers the slit between two stacked boxes)
BOX_EDGE_RGBA = "0.12 0.12 0.12 0.85"
SKY = '<asset><texture type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.8 0.84 0.9" width="64" height="64"/></asset>'


def _log_fraction(value: float, low: float, high: float) -> float:
    if high <= low:
        return 0.0
    return float(np.clip(np.log(value / low) / np.log(high / low), 0.0, 1.0))


def box_colour(box: Box, types: Sequence[Box]) -> tuple[float, float, float, float]:
    """RGBA of `box` among the scenario's `types`: hue from rigidity, lightness from density."""
    rigidities, densities = [b.rigidity for b in types] or [box.rigidity], [b.density for b in types] or [box.density]
    t = _log_fraction(box.rigidity, min(rigidities), max(rigidities)) * (len(RIGIDITY_HUES) - 1)
    k = min(int(t), len(RIGIDITY_HUES) - 2)
    hue = RIGIDITY_HUES[k] + (t - k) * (RIGIDITY_HUES[k + 1] - RIGIDITY_HUES[k])
    shade = LIGHT + _log_fraction(box.density, min(densities), max(densities)) * (DARK - LIGHT)
    rgb = np.clip(1.0 - (1.0 - hue) * (2.0 - shade) if shade > 1.0 else hue * shade, 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _size_text(box: Box) -> str:
    return "x".join(f"{s:g}" for s in box.size)


def box_text(box: Box, unit: str) -> str:
    """A box type in words, e.g. "6x6x4 inch, 500 kg/m³, rigidity 0.5"."""
    return f"{_size_text(box)} {unit}, {box.density:g} kg/m³, rigidity {box.rigidity:g}"


def legend_entries(scenario: Scenario) -> list[tuple[tuple, str]]:
    """(colour, text) per distinct (density, rigidity) of the scenario's box types, sizes listed."""
    groups: dict[tuple[float, float], list[Box]] = {}
    for box in scenario.box_types:
        groups.setdefault((box.density, box.rigidity), []).append(box)
    entries = []
    for (density, rigidity), boxes in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        sizes = ", ".join(_size_text(b) for b in boxes)
        entries.append((box_colour(boxes[0], scenario.box_types),
                        f"rigidity {rigidity:g}, {density:g} kg/m³: {sizes} {scenario.unit}"))
    return entries


def add_legend(fig, scenario: Scenario, ended: bool = False, extra: Sequence[tuple[tuple, str]] = (),
               ncol: int = 2, fontsize: float = 8.0, y: float = 0.0) -> None:
    """The box-type legend along the bottom of `fig` (plus the ended-box swatch and `extra` entries)."""
    from matplotlib.patches import Patch

    entries = legend_entries(scenario) + list(extra)
    if ended:
        entries.append((ENDED_RGBA, "box that ended the episode"))
    handles = [Patch(facecolor=c, edgecolor="0.25", label=text) for c, text in entries]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, y), ncol=ncol, fontsize=fontsize,
               frameon=False, handlelength=1.4, columnspacing=1.2)


def legend_rows(scenario: Scenario, ended: bool = False, ncol: int = 2) -> int:
    """Rows `add_legend` takes, so callers can leave room for it."""
    return -(-(len(legend_entries(scenario)) + int(ended)) // ncol)


# ---- the ending of an episode ----------------------------------------------------------------
@dataclass(frozen=True)
class Ending:
    """The placement that ended an episode and its verdict, in words a picture can carry."""

    placed: PlacedBox
    reason: str | None            # "drift" | "tilt" | "sink" | "infeasible" | ... ; None: it held
    measures: Mapping[str, float]

    @classmethod
    def of(cls, placed: PlacedBox, verdict) -> "Ending":
        """From an oracle/arm Verdict or its `as_dict()` (keys stable, reason, drift, tilt_deg, sink)."""
        data = verdict if isinstance(verdict, Mapping) else verdict.as_dict()
        measures = {k: float(data[k]) for k in ("drift", "tilt_deg", "sink") if data.get(k) is not None}
        reason = None if data.get("stable") else data.get("reason") or "unstable"
        return cls(placed, reason, measures)

    @property
    def collapsed(self) -> bool:
        return self.reason in ("drift", "tilt", "sink")

    def text(self, scenario: Scenario, rest_drop: float | None = None) -> str:
        """E.g. "sink 0.70 in > 0.5 in" for a collapse, "infeasible" otherwise, "held" if stable;
        `rest_drop` (scenario units): how much lower than placed the box came to rest."""
        name = box_text(self.placed.box, scenario.unit)
        if self.reason is None:
            return f"{name}: held"
        if not self.collapsed:
            return f"{name}: {self.reason}"
        key, unit, limit = {"drift": ("drift", f" {scenario.unit}", scenario.thresholds.drift),
                            "tilt": ("tilt_deg", "°", scenario.thresholds.tilt_deg),
                            "sink": ("sink", f" {scenario.unit}", scenario.thresholds.sink)}[self.reason]
        value = self.measures.get(key, float("nan"))
        rest = "" if rest_drop is None else f"; at rest {rest_drop:.1f} {scenario.unit} below its placed height"
        return f"{name}\n{self.reason} {value:.2f}{unit} > {limit:g}{unit}{rest}"


def collapsed_state(state: PalletState, placed: PlacedBox, max_time: float = 2.0) -> tuple[PalletState, float]:
    """`state` plus `placed`, every affected box simulated to rest (no early exit): the pile after a
    collapse, and how far below its placed height the new box came to rest (scenario units)."""
    from pallet_suite.physics.scene import GAP_M
    from pallet_suite.physics.oracle import NEW, SettleConfig, StabilityOracle
    from pallet_suite.physics.world import release_pose

    oracle = StabilityOracle(state.scenario, SettleConfig(max_time=max_time, early_exit=False))
    verdict = oracle.scene(state, placed).run(release_pose(state, placed))
    after = state.copy()
    for row, index in enumerate(verdict.simulated):
        if index != NEW:
            after.poses[index] = verdict.settled[row]
    after.add(placed, verdict.settled[-1])
    drop = (release_pose(state, placed)[2] - GAP_M - verdict.settled[-1][2]) / state.scenario.metres_per_unit
    return after, float(drop)


# ---- drawing -------------------------------------------------------------------------------
def caption(state: PalletState, title: str | None = None) -> str:
    """The picture's title: the caller's, else the box count and utilisation."""
    return title or f"{len(state.placed)} boxes, utilisation {state.utilization:.2f}"


def colours(state: PalletState, highlight: int | None = None) -> list[tuple]:
    """Per placed box: its type colour, or ENDED_RGBA for `highlight`."""
    types = state.scenario.box_types
    return [ENDED_RGBA if i == highlight else box_colour(p.box, types) for i, p in enumerate(state.placed)]


def draw_pallet(ax, state: PalletState, highlight: int | None = None, title: str | None = None,
                ticks: bool = True, fontsize: float = 10.0) -> None:
    """Draw the placed boxes of `state` on a 3D matplotlib axis (scenario units); `highlight` outlined."""
    scenario = state.scenario
    res = scenario.resolution
    length, width = scenario.pallet_size
    # matplotlib sorts whole collections by depth and gets piles wrong: draw far to near, bottom to top.
    ax.computed_zorder = False
    ax.bar3d(0, 0, -0.6 * res, length, width, 0.6 * res, color=PALLET_SLAB_RGBA, shade=True)
    az = np.radians(AZIMUTH)
    order = sorted(range(len(state.placed)), key=lambda i: (state.placed[i].cell[2], np.cos(az) *
                   state.placed[i].cell[0] + np.sin(az) * state.placed[i].cell[1]))
    fills = colours(state, highlight)
    for i in order:
        placed = state.placed[i]
        x, y, z = (c * res for c in placed.cell)
        dx, dy, dz = (e * res for e in placed.extent)
        edge, lw = ((0.0, 0.0, 0.0, 1.0), 1.6) if i == highlight else ((0.1, 0.1, 0.1, 0.85), 0.6)
        ax.bar3d(x, y, z, dx, dy, dz, color=fills[i], shade=True, edgecolor=edge, linewidth=lw)
    ax.set_xlim(0, length)
    ax.set_ylim(0, width)
    ax.set_zlim(0, scenario.max_height)
    ax.set_box_aspect((length, width, scenario.max_height))
    if ticks:
        ax.set_xlabel(f"x ({scenario.unit})")
        ax.set_ylabel(f"y ({scenario.unit})")
        ax.set_zlabel(f"z ({scenario.unit})")
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
    ax.view_init(elev=28, azim=AZIMUTH)
    ax.set_title(caption(state, title), fontsize=fontsize)


def _box_xml(state: PalletState, index: int, rgba: tuple, inset: float, edge: float, edge_rgba: str) -> str:
    """Box `index` at its pose for the picture only (no physics): `inset` (m) smaller on every face, so
    no two boxes share a face to z-fight over, with its twelve edges drawn as capsules of radius `edge`,
    so stacked boxes of one colour stay apart."""
    from pallet_suite.physics.world import placed_physics

    phys = placed_physics(state, index)
    pose = state.poses[index]
    hx, hy = (h - inset for h in phys.half_size[:2])
    hz = phys.half_size[2] + pose[7] / 2 - inset
    corners = np.array([[sx * hx, sy * hy, inset + hz + sz * hz] for sx in (-1, 1) for sy in (-1, 1)
                        for sz in (-1, 1)])
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    geoms = "".join(f'<geom type="capsule" fromto="{" ".join(f"{v:.5f}" for v in (*corners[a], *corners[b]))}" '
                    f'size="{edge:.5f}" rgba="{edge_rgba}" contype="0" conaffinity="0"/>' for a, b in edges)
    fill = " ".join(f"{c:.4f}" for c in rgba)
    quat = " ".join(f"{q:.6f}" for q in pose[3:7])
    return (f'<body pos="{" ".join(f"{p:.5f}" for p in pose[:3])}" quat="{quat}">'
            f'<geom type="box" size="{hx:.5f} {hy:.5f} {hz:.5f}" pos="0 0 {inset + hz:.5f}" rgba="{fill}" '
            f'contype="0" conaffinity="0"/>{geoms}</body>')


def _camera(scenario: Scenario):
    import mujoco

    metres = scenario.metres_per_unit
    size = (scenario.pallet_size[0] * metres, scenario.pallet_size[1] * metres)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [size[0] / 2, size[1] / 2, scenario.max_height * metres / 4]
    camera.distance = 2.1 * max(size[0], size[1], scenario.max_height * metres)
    camera.azimuth, camera.elevation = -125.0, -28.0
    return camera


def project(camera, point, width: int, height: int, fovy_deg: float = 45.0) -> tuple[float, float]:
    """Pixel (column, row) of a world point in a MuJoCo free camera's image."""
    az, el = np.radians(camera.azimuth), np.radians(camera.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    eye = np.asarray(camera.lookat) - camera.distance * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(point, float) - eye
    depth = rel @ forward
    scale = (height / 2) / np.tan(np.radians(fovy_deg) / 2) / depth
    return float(width / 2 + scale * (rel @ right)), float(height / 2 - scale * (rel @ up))


def render_mujoco(state: PalletState, width: int = WIDTH, height: int = HEIGHT,
                  highlight: int | None = None) -> np.ndarray:
    """RGB image of the pile at its settled poses, rendered offscreen by MuJoCo (EGL); `highlight` outlined."""
    import mujoco

    from pallet_suite.physics.scene import PALLET_RGBA, scene_xml
    from pallet_suite.physics.world import release_pose

    scenario = state.scenario
    metres = scenario.metres_per_unit
    size = (scenario.pallet_size[0] * metres, scenario.pallet_size[1] * metres)
    bodies = []
    for i, colour in enumerate(colours(state, highlight)):
        if not np.any(state.poses[i, 3:7]):
            state.poses[i] = release_pose(state, state.placed[i])
        ended = i == highlight
        bodies.append(_box_xml(state, i, colour, inset=BOX_INSET_M,
                               edge=max((HIGHLIGHT_EDGE if ended else BOX_EDGE) * max(size), 2 * BOX_INSET_M),
                               edge_rgba="0.05 0.05 0.05 1" if ended else BOX_EDGE_RGBA))
    slab = (f'<geom type="box" size="{size[0] / 2} {size[1] / 2} 0.04" pos="{size[0] / 2} {size[1] / 2} -0.0401" '
            f'rgba="{PALLET_SLAB}" contype="0" conaffinity="0"/>'
            f'<geom type="plane" size="{4 * size[0]} {4 * size[1]} 0.01" pos="{size[0] / 2} {size[1] / 2} -0.08" '
            f'rgba="{GROUND}" contype="0" conaffinity="0"/>')
    # The physics floor is the pallet's top face; hide it so the pallet slab and the ground show.
    xml = scene_xml(bodies, size, extra_static=slab).replace(f'rgba="{PALLET_RGBA}"', 'rgba="0 0 0 0"')
    xml = xml.replace("<visual>", f"<visual>{LOOK}", 1).replace("<worldbody>", f"{SKY}<worldbody>", 1)
    # The scene's sun casts shadows that speckle every lit top (shadow acne); the edges give the depth.
    xml = xml.replace('directional="true"/>', 'directional="true" castshadow="false"/>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, height, width)
    try:
        renderer.update_scene(data, _camera(scenario))
        return renderer.render()
    finally:
        renderer.close()


def _box_centre(state: PalletState, index: int) -> np.ndarray:
    pose = state.poses[index]
    extent = np.array(state.placed[index].extent) * state.scenario.resolution * state.scenario.metres_per_unit
    return pose[:3] + np.array([0.0, 0.0, extent[2] + pose[7]])


def render_pallet(state: PalletState, path: str | Path, highlight: int | None = None,
                  title: str | None = None, ended: tuple[PlacedBox, object] | None = None,
                  size: tuple[int, int] = (WIDTH, HEIGHT)) -> Path:
    """Write a PNG of the pallet with its caption and box-type legend.

    highlight: index of a placed box to outline (drawn in ENDED_RGBA).
    ended: `(placed, verdict)` for the placement that ended the episode, not yet in `state`
        (`placed` from `state.candidate(box, orientation, x, y)`; `verdict` an oracle or arm Verdict,
        its `as_dict()`, or `{"stable": False, "reason": "infeasible"}`). The box is added, outlined
        and named with its verdict against the threshold; a collapse is settled to rest first.
    size: (width, height) of the MuJoCo render in pixels.

    MuJoCo's offscreen renderer draws the settled pile; where no GL context can be made, a
    matplotlib drawing of the grid is written instead.
    """
    ending, rest_drop = None, None
    if ended is not None:
        ending = Ending.of(*ended)
        if ending.collapsed:
            state, rest_drop = collapsed_state(state, ending.placed)
        else:
            state = with_box(state, ending.placed)
        highlight = len(state.placed) - 1
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        image = render_mujoco(state, width=size[0], height=size[1], highlight=highlight)
    except Exception:  # no EGL/OSMesa context on this machine: fall back to a plot
        image = None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = legend_rows(state.scenario, ended=highlight is not None)
    legend_px = 22 * rows + 10
    if image is not None:
        height, width = image.shape[:2]
        fig = plt.figure(figsize=(width / 100, (height + 40 + legend_px) / 100), dpi=100)
        ax = fig.add_axes((0.0, legend_px / (height + 40 + legend_px), 1.0, height / (height + 40 + legend_px)))
        ax.imshow(image)
        ax.set_axis_off()
        fig.suptitle(caption(state, title), y=0.995, va="top")
        if ending is not None:
            u, v = project(_camera(state.scenario), _box_centre(state, highlight), width, height)
            ax.annotate(ending.text(state.scenario, rest_drop), xy=(u, v), xytext=(0.02, 0.97), textcoords="axes fraction",
                        va="top", fontsize=9, color="black",
                        bbox=dict(boxstyle="round", facecolor="white", edgecolor=ENDED_RGBA, alpha=0.9),
                        arrowprops=dict(arrowstyle="->", color=ENDED_RGBA, lw=1.5))
    else:
        fig = plt.figure(figsize=(6.5, 5.5 + legend_px / 110), dpi=110)
        bottom = legend_px / (605 + legend_px)
        draw_pallet(fig.add_axes((0.05, bottom + 0.02, 0.9, 0.9 - bottom), projection="3d"), state, highlight, title)
        if ending is not None:
            fig.text(0.02, 0.95, ending.text(state.scenario, rest_drop), fontsize=9, color=ENDED_RGBA)
    add_legend(fig, state.scenario, ended=highlight is not None)
    fig.savefig(path)
    plt.close(fig)
    return path


def with_box(state: PalletState, placed: PlacedBox) -> PalletState:
    """A copy of `state` with `placed` added at its cell (a box that ended an episode, drawn where it went)."""
    after = state.copy()
    after.add(placed)
    return after


def render_before_after(before: PalletState, after: PalletState, path: str | Path, marked: Sequence[int],
                        title: str, labels: tuple[str, str] = ("before", "after")) -> Path:
    """Write a PNG of one pile at two sets of poses side by side (the same boxes in `before` and `after`),
    the boxes of `marked` ringed and numbered in the second: what the transport test moved.

    MuJoCo renders both where a GL context can be made; otherwise a matplotlib drawing of the grid is
    written, the marked boxes dotted at their final centres.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        images = [render_mujoco(state) for state in (before, after)]
    except Exception:  # no EGL/OSMesa context on this machine: fall back to a plot
        images = None
    centres = [_box_centre(after, i) for i in marked]
    legend_px = 22 * legend_rows(before.scenario) + 10
    fig = plt.figure(figsize=(2 * WIDTH / 100, (HEIGHT + 40 + legend_px) / 100), dpi=100)
    bottom = legend_px / (HEIGHT + 40 + legend_px)
    for column, (state, label) in enumerate(zip((before, after), labels)):
        box = (column / 2, bottom, 0.5, HEIGHT / (HEIGHT + 40 + legend_px))
        if images is not None:
            ax = fig.add_axes(box)
            ax.imshow(images[column])
            ax.set_axis_off()
            ax.set_title(label)
            if column:
                for index, centre in zip(marked, centres):
                    u, v = project(_camera(state.scenario), centre, WIDTH, HEIGHT)
                    ax.scatter([u], [v], s=320, facecolors="none", edgecolors=[ENDED_RGBA], linewidths=2.5)
                    ax.annotate(str(index), (u, v), xytext=(8, 8), textcoords="offset points", color=ENDED_RGBA,
                                fontsize=10, weight="bold")
        else:
            ax = fig.add_axes(box, projection="3d")
            draw_pallet(ax, state, title=label)
            if column and centres:
                unit = state.scenario.metres_per_unit
                points = np.array(centres) / unit
                ax.scatter(points[:, 0], points[:, 1], points[:, 2], s=80, color=ENDED_RGBA, depthshade=False)
    fig.suptitle(title, y=0.995, va="top")
    add_legend(fig, before.scenario, extra=[(ENDED_RGBA, "displaced box (ringed, numbered by placement)")]
               if marked else ())
    fig.savefig(path)
    plt.close(fig)
    return path
