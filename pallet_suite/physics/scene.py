"""The one place the palletizing physics is defined: options, box bodies and the pallet floor.

Rigidity is modelled as crush strength, not contact softness. Soft contacts in MuJoCo are
acceleration-defined, so their sink barely depends on load and cannot tell a heavy box from a light
one. Instead each box carries a thin lid on a slide joint whose dry friction (`frictionloss`) is the
load the box top bears before it buckles, as in a box compression test: below that load the lid
holds rigidly, above it the lid gives way by the crush travel. The lid's slide joint carries the
box's mass as armature (inertia of that one joint, no weight): MuJoCo's contacts give way in
proportion to the inverse inertia they push against, so on the bare lid (tens of grams) a carton
standing on a box sank load-proportionally into it (a 17 kg carton 6 mm into a 6 mm lid, until
the box-box collider lost the contact or reported one 150 mm deep), and loaded lids crept; against
the box's own mass a load meets what it meets on a rigid box top. The teleport oracle, the labeller and
the robosuite `Palletize` task all build boxes from `box_body_xml`, and all run under
`OPTION_ATTRS` (robosuite's own global options), so their verdicts agree.

Friction is Coulomb friction per contact (elliptic cones, so a box starts to slide when the
tangential force reaches mu times the normal force in any direction). A box's faces carry its
type's coefficient (`Scenario.friction_of`); two boxes in contact use the larger of their two
(MuJoCo's rule for geoms of equal priority). The pallet top outranks the boxes (`priority`), so
every box-pallet contact uses the scenario's box-pallet coefficient exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.scenario import PALLET_TOP_FRICTION, Scenario

TIMESTEP = 0.002
# robosuite's base.xml options plus its simulation timestep; the teleport scene uses the same.
OPTION_ATTRS = {"timestep": f"{TIMESTEP}", "impratio": "20", "cone": "elliptic", "density": "1.2",
                "viscosity": "0.00002", "integrator": "Euler"}
LID_THICKNESS_M = 0.006
GAP_M = 0.001
# Cartons on a pallet stand with a little play between them: each collision box is this much
# narrower than its grid cell footprint, so neighbours standing side by side do not grind against
# each other (and do not cost the solver dozens of side contacts per box).
SIDE_CLEARANCE_M = 0.002
GRAVITY = 9.81
# The pallet's top face (the floor of the teleport scene, the pallet geom of the robosuite task):
# sliding coefficient, then MuJoCo's torsional and rolling ones, kept small and the same on every geom.
PALLET_FRICTION = f"{PALLET_TOP_FRICTION} 0.005 0.0001"
PALLET_RGBA = "0.55 0.45 0.3 1"


@dataclass(frozen=True)
class BoxPhysics:
    """Physical parameters of one box in one orientation, in SI units."""

    half_size: tuple[float, float, float]
    density: float
    crush_capacity_n: float
    crush_travel_m: float
    friction: float

    @property
    def height(self) -> float:
        return 2 * self.half_size[2]

    @property
    def mass(self) -> float:
        return 8 * self.half_size[0] * self.half_size[1] * self.half_size[2] * self.density


def box_physics(scenario: Scenario, box: Box, orientation: int) -> BoxPhysics:
    """Size in metres, crush capacity of the top face, how far it gives way when crushed, its faces' friction."""
    scale = scenario.metres_per_unit
    size = [s * scale for s in box.oriented_size(orientation)]
    capacity = scenario.crush.capacity_newton(box.rigidity, size[0] * size[1])
    travel = min(scenario.crush.travel * scale, scenario.crush.max_travel_fraction * size[2])
    return BoxPhysics((size[0] / 2, size[1] / 2, size[2] / 2), box.density, capacity, travel,
                      scenario.friction_of(box))


def friction_attr(mu: float) -> str:
    """A geom's `friction` attribute for sliding coefficient `mu`."""
    return f"{mu:.9g} 0.005 0.0001"


def _vec(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def box_body_xml(name: str, phys: BoxPhysics, pos, quat=(1.0, 0.0, 0.0, 0.0), *, free: bool = True,
                 crush: float = 0.0, friction: float | None = None, rgba=(0.75, 0.6, 0.4, 1.0)) -> str:
    """MJCF for a box whose body frame sits at the centre of its bottom face.

    A free box has a lid on a slide joint (`<name>_crush`, range [-travel, 0]); `crush` is the
    lid's starting position. A static box is one rigid geom of its current (crushed) height.
    Collision geoms are SIDE_CLEARANCE_M narrower than the box in x and y; their friction is
    `friction`, by default the box type's (`phys.friction`).
    """
    hz = phys.half_size[2]
    hx, hy = (h - SIDE_CLEARANCE_M / 2 for h in phys.half_size[:2])
    fr = friction_attr(phys.friction if friction is None else friction)
    if not free:
        height = 2 * hz + crush
        return (f'<body name="{name}" pos="{_vec(pos)}" quat="{_vec(quat)}">'
                f'<geom name="{name}_geom" type="box" size="{hx:.9g} {hy:.9g} {height / 2:.9g}" '
                f'pos="0 0 {height / 2:.9g}" friction="{fr}" rgba="{_vec(rgba)}"/></body>')
    lid = LID_THICKNESS_M
    # The base stops `travel` short of the lid so a buckling lid has room to give way; its mass is
    # set explicitly so base and lid weigh what the whole box does.
    base_h = 2 * hz - lid - phys.crush_travel_m
    lid_mass = phys.density * 4 * phys.half_size[0] * phys.half_size[1] * lid
    base_mass = phys.mass - lid_mass
    return (f'<body name="{name}" pos="{_vec(pos)}" quat="{_vec(quat)}">'
            f'<freejoint name="{name}_free"/>'
            f'<geom name="{name}_geom" type="box" size="{hx:.9g} {hy:.9g} {base_h / 2:.9g}" '
            f'pos="0 0 {base_h / 2:.9g}" mass="{base_mass:.9g}" friction="{fr}" rgba="{_vec(rgba)}"/>'
            f'<geom name="{name}_shell" type="box" size="{hx:.9g} {hy:.9g} {phys.crush_travel_m / 2:.9g}" '
            f'pos="0 0 {base_h + phys.crush_travel_m / 2:.9g}" contype="0" conaffinity="0" mass="0" '
            f'rgba="{_vec(rgba)}"/>'
            f'<body name="{name}_lid" pos="0 0 {2 * hz - lid / 2:.9g}">'
            f'<joint name="{name}_crush" type="slide" axis="0 0 1" limited="true" range="{-phys.crush_travel_m:.9g} 0" '
            f'ref="0" armature="{phys.mass:.9g}" frictionloss="{phys.crush_capacity_n:.9g}" '
            f'damping="{5.0 * phys.mass + 1.0:.9g}" '
            f'solreffriction="0.004 1" solimpfriction="0.9999 0.99999 0.001"/>'
            f'<geom name="{name}_lid_geom" type="box" size="{hx:.9g} {hy:.9g} {lid / 2:.9g}" '
            f'mass="{lid_mass:.9g}" friction="{fr}" rgba="{_vec(rgba)}"/>'
            f'</body></body>')


def option_xml() -> str:
    attrs = " ".join(f'{k}="{v}"' for k, v in OPTION_ATTRS.items())
    return f"<option {attrs}/>"


def scene_xml(bodies: list[str], floor_size_m: tuple[float, float], extra_static: str = "",
              pallet_friction: float = PALLET_TOP_FRICTION) -> str:
    """A complete teleport scene: shared options, the pallet top as a floor at z = 0 whose coefficient
    `pallet_friction` (the scenario's box-pallet one) governs its contacts, and the boxes."""
    fx, fy = floor_size_m
    return (f'<mujoco model="pallet">{option_xml()}'
            f'<size memory="8M"/>'
            f'<visual><global offwidth="1280" offheight="960"/></visual>'
            f'<worldbody>'
            f'<light pos="{fx / 2} {fy / 2} 3" dir="0 0 -1" directional="true"/>'
            f'<geom name="pallet_top" type="plane" size="{fx * 4} {fy * 4} 0.01" pos="{fx / 2} {fy / 2} 0" '
            f'friction="{friction_attr(pallet_friction)}" priority="1" rgba="{PALLET_RGBA}"/>'
            f'{extra_static}{"".join(bodies)}</worldbody></mujoco>')


def yaw_quat(yaw_rad: float) -> np.ndarray:
    return np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])
