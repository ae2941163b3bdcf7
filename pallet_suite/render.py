"""Pictures of a pallet: a MuJoCo offscreen render of the settled pile, or a matplotlib drawing without GL.

Boxes are coloured by rigidity and density (soft light pale, hard heavy dark); a highlighted box
(the one that collapsed) is red.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.pallet import PalletState

HIGHLIGHT = (0.85, 0.1, 0.1, 1.0)


def box_colour(density: float, rigidity: float, max_density: float, max_rigidity: float) -> tuple:
    """Soft light boxes pale, hard heavy boxes dark: what a person checks first on a pallet."""
    hardness = min(1.0, rigidity / max_rigidity) if max_rigidity else 0.0
    weight = min(1.0, density / max_density) if max_density else 0.0
    return (0.95 - 0.45 * hardness, 0.8 - 0.45 * weight, 0.55 - 0.35 * hardness, 1.0)


def caption(state: PalletState, title: str | None = None) -> str:
    """The picture's title: the caller's, else the box count and utilisation."""
    return title or f"{len(state.placed)} boxes, utilisation {state.utilization:.2f}"


def draw_pallet(ax, state: PalletState, highlight: int | None = None, title: str | None = None) -> None:
    """Draw the placed boxes of `state` on a 3D matplotlib axis (grid units)."""
    scenario = state.scenario
    res = scenario.resolution
    length, width = scenario.pallet_size
    ax.bar3d(0, 0, -0.6 * res, length, width, 0.6 * res, color=(0.6, 0.45, 0.25, 1.0), shade=True)
    for placed, colour in zip(state.placed, _colours(state, highlight)):
        x, y, z = (c * res for c in placed.cell)
        dx, dy, dz = (e * res for e in placed.extent)
        ax.bar3d(x, y, z, dx, dy, dz, color=colour, shade=True, edgecolor=(0.2, 0.2, 0.2, 0.6), linewidth=0.4)
    ax.set_xlim(0, length)
    ax.set_ylim(0, width)
    ax.set_zlim(0, scenario.max_height)
    ax.set_box_aspect((length, width, scenario.max_height))
    ax.set_xlabel(f"x ({scenario.unit})")
    ax.set_ylabel(f"y ({scenario.unit})")
    ax.view_init(elev=28, azim=-58)
    ax.set_title(caption(state, title))


def _colours(state: PalletState, highlight: int | None) -> list[tuple]:
    types = state.scenario.box_types
    max_density, max_rigidity = max(b.density for b in types), max(b.rigidity for b in types)
    colours = []
    for i, p in enumerate(state.placed):
        base = box_colour(p.box.density, p.box.rigidity, max_density, max_rigidity)
        shade = 1.0 - 0.07 * ((i * 7) % 4)  # neighbours differ slightly so box edges read
        colours.append(HIGHLIGHT if i == highlight else (base[0] * shade, base[1] * shade, base[2] * shade, 1.0))
    return colours


def render_mujoco(state: PalletState, width: int = 800, height: int = 600,
                  highlight: int | None = None) -> np.ndarray:
    """RGB image of the pile at its settled poses, rendered offscreen by MuJoCo (EGL)."""
    import mujoco

    from pallet_suite.physics.scene import PALLET_RGBA, box_body_xml, scene_xml
    from pallet_suite.physics.world import placed_physics, release_pose

    scenario = state.scenario
    metres = scenario.metres_per_unit
    bodies = []
    for i, colour in enumerate(_colours(state, highlight)):
        pose = state.poses[i] if np.any(state.poses[i, 3:7]) else release_pose(state, state.placed[i])
        bodies.append(box_body_xml(f"b{i}", placed_physics(state, i), pose[:3], pose[3:7], free=False,
                                   crush=pose[7], rgba=colour))
    size = (scenario.pallet_size[0] * metres, scenario.pallet_size[1] * metres)
    slab = (f'<geom type="box" size="{size[0] / 2} {size[1] / 2} 0.04" pos="{size[0] / 2} {size[1] / 2} -0.0401" '
            f'rgba="0.45 0.33 0.2 1" contype="0" conaffinity="0"/>'
            f'<geom type="plane" size="{4 * size[0]} {4 * size[1]} 0.01" pos="{size[0] / 2} {size[1] / 2} -0.08" '
            f'rgba="0.32 0.34 0.38 1" contype="0" conaffinity="0"/>')
    # The physics floor is the pallet's top face; hide it so the pallet slab and the ground show.
    xml = scene_xml(bodies, size, extra_static=slab).replace(f'rgba="{PALLET_RGBA}"', 'rgba="0 0 0 0"')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [size[0] / 2, size[1] / 2, scenario.max_height * metres / 3]
    camera.distance = 2.6 * max(size[0], size[1], scenario.max_height * metres)
    camera.azimuth, camera.elevation = -125.0, -28.0
    renderer = mujoco.Renderer(model, height, width)
    try:
        renderer.update_scene(data, camera)
        return renderer.render()
    finally:
        renderer.close()


def render_pallet(state: PalletState, path: str | Path, highlight: int | None = None,
                  title: str | None = None) -> Path:
    """Write a PNG of the pallet (highlight: index of a box drawn red, e.g. the one that collapsed).

    MuJoCo's offscreen renderer draws the settled pile; where no GL context can be made, a
    matplotlib drawing of the grid is written instead. Either way the picture carries its caption.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        image = render_mujoco(state, highlight=highlight)
    except Exception:  # no EGL/OSMesa context on this machine: fall back to a plot
        image = None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if image is not None:
        height, width = image.shape[:2]
        fig = plt.figure(figsize=(width / 100, height / 100 + 0.4), dpi=100)
        ax = fig.add_axes((0.0, 0.0, 1.0, height / (height + 40)))
        ax.imshow(image)
        ax.set_axis_off()
        fig.suptitle(caption(state, title), y=0.99, va="top")
    else:
        fig = plt.figure(figsize=(6, 5), dpi=110)
        ax = fig.add_subplot(projection="3d")
        draw_pallet(ax, state, highlight, title)
        fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
