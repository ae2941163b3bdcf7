"""Scenarios: the pallet, the box catalog, the buffer, noise and stability thresholds, validated on load."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pallet_suite.boxes import DENSITY, ORIENTATIONS, RIGIDITY, Z_ONLY_ORIENTATIONS, Box, expand_catalog
from pallet_suite.catalog_draw import CatalogDraw, parse_catalog_draw
from pallet_suite.errors import PalletError, ScenarioError
from pallet_suite.resources import ASSETS_DIR, asset  # noqa: F401  (ASSETS_DIR: re-exported for older importers)
from pallet_suite.schema import Bound, integer, mapping
from pallet_suite.schema import name as schema_name
from pallet_suite.yaml_files import read_yaml

SCENARIO_DIR = asset("scenarios")
UNITS_TO_METRES = {"inch": 0.0254, "m": 1.0, "cm": 0.01, "mm": 0.001}
# Bounds on a scenario's size: every episode allocates voxel grids and label maps of the grid, and
# a box list and buffer of the catalog. Far above the presets (12,500 cells, 125 boxes, buffer 10).
MAX_GRID_CELLS = 1_000_000
MAX_BOXES = 10_000
MAX_BUFFER = 100
# Coulomb coefficient of the pallet's top face (wood; a judgment, see docs/physics.md): what a box on
# the pallet has always met. Scenarios set box-box and box-pallet coefficients in `physics.friction`.
PALLET_TOP_FRICTION = 0.6


@dataclass(frozen=True)
class Thresholds:
    """Per-box limits that turn a settled pile into a verdict (scenario units and degrees)."""

    drift: float
    tilt_deg: float
    sink: float


@dataclass(frozen=True)
class Noise:
    """Placement noise: x-y standard deviation (scenario units) and yaw standard deviation (degrees)."""

    xy_std: float
    yaw_std_deg: float

    @property
    def exact(self) -> bool:
        return self.xy_std == 0 and self.yaw_std_deg == 0


EXACT = Noise(0.0, 0.0)


@dataclass(frozen=True)
class CrushModel:
    """Load a box top bears before it buckles: strength = coefficient_pa * rigidity**exponent (Pa of top area).

    `travel` is how far a buckled top gives way (scenario units), capped at `max_travel_fraction`
    of the box height.
    """

    coefficient_pa: float = 10000.0
    exponent: float = 2.0
    travel: float = 2.0
    max_travel_fraction: float = 0.4

    def capacity_newton(self, rigidity: float, top_area_m2: float) -> float:
        return self.coefficient_pa * rigidity ** self.exponent * top_area_m2


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a palletizing problem; sizes are in `unit` (inches for the presets)."""

    name: str
    unit: str
    pallet_size: tuple[float, float]
    max_height: float
    resolution: float
    buffer_size: int
    orientations: tuple[int, ...]
    catalog: tuple[tuple[Box, int], ...]
    noise: Noise
    thresholds: Thresholds
    crush: CrushModel = field(default_factory=CrushModel)
    friction: float = 0.5
    pallet_friction: float = PALLET_TOP_FRICTION
    box_friction: tuple[tuple[Box, float], ...] = ()
    empty_slot_penalty: float = -1.0
    source: str = ""
    execution_noise: Noise = EXACT
    arm: str | None = None
    transport_k: float | None = None  # `transport: {k: ...}`: each finished pallet is tested at k*g (EUMOS 40509)
    catalog_draw: CatalogDraw | None = None  # `catalog_draw: {...}`: a new catalog every episode

    def drawn(self, rng) -> "Scenario":
        """The scenario of one episode: with `catalog_draw`, a catalog drawn from it with `rng` (and no draw
        left; drawn boxes take the box-box friction, per-type coefficients name reference boxes only); without,
        this scenario, no randomness used."""
        if self.catalog_draw is None:
            return self
        return replace(self, catalog=self.catalog_draw.draw(rng), box_friction=(), catalog_draw=None)

    def with_execution_noise(self, on: bool | None) -> "Scenario":
        """This scenario with execution noise switched on or off (None: as the file says).

        On means the file's `execution_noise`, or the labelling noise when the file sets none.
        """
        if on is None:
            return self
        if not on:
            return replace(self, execution_noise=EXACT)
        return self if not self.execution_noise.exact else replace(self, execution_noise=self.noise)

    def with_transport(self, k: float | None) -> "Scenario":
        """This scenario with its transport test at `k` g (None: as the file says); ScenarioError outside TRANSPORT_K."""
        if k is None:
            return self
        return replace(self, transport_k=TRANSPORT_K.check(k, "transport.k", ScenarioError))

    def friction_of(self, box: Box) -> float:
        """The friction coefficient of `box`'s faces: its catalogue entry's `friction`, else the box-box one."""
        return next((mu for typed, mu in self.box_friction if typed == box), self.friction)

    @property
    def grid_shape(self) -> tuple[int, int, int]:
        """(L, W, H) cells of the voxel grid."""
        return (round(self.pallet_size[0] / self.resolution), round(self.pallet_size[1] / self.resolution),
                round(self.max_height / self.resolution))

    @property
    def metres_per_unit(self) -> float:
        return UNITS_TO_METRES[self.unit]

    @property
    def boxes(self) -> list[Box]:
        return expand_catalog(self.catalog)

    @property
    def box_types(self) -> list[Box]:
        return [box for box, _ in self.catalog]

    @property
    def pallet_volume(self) -> float:
        return self.pallet_size[0] * self.pallet_size[1] * self.max_height

    @property
    def max_reachable_utilization(self) -> float:
        """All boxes placed: the ceiling of space utilisation for this box set."""
        return min(1.0, sum(b.volume for b in self.boxes) / self.pallet_volume)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "unit": self.unit,
            "pallet": {"length": self.pallet_size[0], "width": self.pallet_size[1],
                       "max_height": self.max_height, "resolution": self.resolution},
            "buffer_size": self.buffer_size, "orientations": list(self.orientations),
            "boxes": [{**box.to_dict(), "count": count,
                       **({"friction": self.friction_of(box)} if self.friction_of(box) != self.friction else {})}
                      for box, count in self.catalog],
            "noise": {"xy_std": self.noise.xy_std, "yaw_std_deg": self.noise.yaw_std_deg},
            "execution_noise": {"xy_std": self.execution_noise.xy_std,
                                "yaw_std_deg": self.execution_noise.yaw_std_deg},
            "stability": {"drift": self.thresholds.drift, "tilt_deg": self.thresholds.tilt_deg,
                          "sink": self.thresholds.sink},
            # A bare number when it says everything (the form every older scenario and checkpoint holds).
            "physics": {"friction": self.friction if self.pallet_friction == max(self.friction, PALLET_TOP_FRICTION)
                        else {"box_box": self.friction, "box_pallet": self.pallet_friction},
                        "crush": {"coefficient_pa": self.crush.coefficient_pa, "exponent": self.crush.exponent,
                                  "travel": self.crush.travel,
                                  "max_travel_fraction": self.crush.max_travel_fraction}},
            "episode": {"empty_slot_penalty": self.empty_slot_penalty},
            **({"arm": self.arm} if self.arm is not None else {}),
            **({"transport": {"k": self.transport_k}} if self.transport_k is not None else {}),
            **({"catalog_draw": self.catalog_draw.to_dict()} if self.catalog_draw is not None else {}),
        }


def preset_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(preset: str | None = None, path: str | Path | None = None) -> Scenario:
    """Load a bundled preset by name or a scenario file; raise ScenarioError naming the bad field."""
    if (preset is None) == (path is None):
        raise ScenarioError("give exactly one of a preset name or a scenario file")
    if preset is not None:
        if not isinstance(preset, str) or not preset or Path(preset).name != preset or preset.startswith("."):
            raise ScenarioError(f"a preset is a bundled scenario's name ({', '.join(preset_names())}), got {preset!r}")
        file = SCENARIO_DIR / f"{preset}.yaml"
        if not file.is_file():
            raise ScenarioError(f"unknown preset '{preset}' (known: {', '.join(preset_names())})")
    else:
        file = Path(path)
    data = read_yaml(file, ScenarioError, "scenario file")
    try:
        return parse_scenario(data, source=str(file))
    except ScenarioError as exc:
        raise ScenarioError(f"{file}: {exc}") from None


# The one default of every entry point that takes a palletising problem (gym env, CLI, labeller): the
# paper's setting. Entry points whose job is to drive the arm (the robosuite task, `pallet deploy`) pass
# ARM_PRESET, the bundled scenario that names the cell's arm.
DEFAULT_PRESET = "paper"
ARM_PRESET = "real"


def resolve_scenario(preset: str | None = None, scenario: Scenario | Mapping[str, Any] | str | Path | None = None,
                     default: str = DEFAULT_PRESET) -> Scenario:
    """The one rule by which the gym env, the robosuite task, the CLI and the labeller pick their scenario.

    `preset` is a bundled scenario's name or a scenario file; `scenario` is a Scenario, a scenario
    mapping (`Scenario.to_dict()`'s form), a scenario file or a bundled name. A name or path follows
    the rule of every bundled asset (`pallet_suite.bundled`): an existing file wins, then something
    that looks like a path (a folder in it, or a .yaml suffix) is a file, else it is a bundled name.
    Both given is a ScenarioError (neither silently wins); neither is the `default` preset
    (DEFAULT_PRESET unless the entry point drives the arm). An empty name is an error, never the default.
    """
    if preset is not None and scenario is not None:
        raise ScenarioError(f"give a preset or a scenario, not both (got preset {preset!r} and scenario "
                            f"{_described(scenario)})")
    if scenario is None:
        return _named(default if preset is None else preset)
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        return parse_scenario(dict(scenario), source="scenario mapping")
    if isinstance(scenario, (str, Path)):
        return _named(scenario)
    raise ScenarioError(f"a scenario is a Scenario, a mapping, a file or a name, got {type(scenario).__name__}")


def _named(value: str | Path) -> Scenario:
    """The scenario a name or path names (see `resolve_scenario`); ScenarioError if it names none."""
    if not isinstance(value, (str, Path)) or not str(value).strip():
        raise ScenarioError(f"an empty scenario name (give a bundled name: {', '.join(preset_names())}; or a file), "
                            f"got {value!r}")
    path = Path(value)
    if path.is_file() or path.name != str(value) or path.suffix in (".yaml", ".yml"):
        return load_scenario(path=path)
    return load_scenario(preset=str(value))


def _described(scenario: object) -> str:
    """A short name of a `scenario` argument for an error line."""
    if isinstance(scenario, Scenario):
        return f"Scenario {scenario.name!r}"
    if isinstance(scenario, Mapping):
        return "a mapping"
    return repr(str(scenario))[:80]


# Known fields of a scenario file, by section (a key outside these is a typo, refused with a "did you mean").
TOP_KEYS = ("name", "unit", "pallet", "buffer_size", "orientations", "boxes", "noise", "execution_noise",
            "stability", "physics", "episode", "arm", "transport", "catalog_draw")
PALLET_KEYS = ("length", "width", "max_height", "resolution")
BOX_ENTRY_KEYS = ("size", "density", "rigidity", "count", "friction")
NOISE_KEYS = ("xy_std", "yaw_std_deg")
STABILITY_KEYS = ("drift", "tilt_deg", "sink")
PHYSICS_KEYS = ("friction", "crush")
FRICTION_KEYS = ("box_box", "box_pallet")
CRUSH_KEYS = ("coefficient_pa", "exponent", "travel", "max_travel_fraction")
EPISODE_KEYS = ("empty_slot_penalty",)
TRANSPORT_KEYS = ("k",)
# Ranges of the fields that do not scale with the pallet (those that do are bounded by it below).
POSITIVE = Bound(0.0, math.inf, low_open=True)
NON_NEGATIVE = Bound(0.0, math.inf)
TILT_DEG = Bound(0.0, 90.0, "deg", low_open=True)
YAW_STD_DEG = Bound(0.0, 180.0, "deg")
FRICTION = Bound(0.01, 10.0)
CRUSH_COEFFICIENT = Bound(1.0, 1e9, "Pa")
CRUSH_EXPONENT = Bound(0.0, 10.0)
TRAVEL_FRACTION = Bound(0.0, 1.0, low_open=True, high_open=True)
EMPTY_SLOT_PENALTY = Bound(-100.0, 100.0)
# The acceleration of the EUMOS 40509 transport test, in g (0.5: the usual road requirement).
TRANSPORT_K = Bound(0.0, 2.0, "g", low_open=True)


def _section(data: dict, key: str, known: tuple[str, ...], default: Any = ...) -> dict:
    """The mapping under `key` with no field outside `known`; `default` ({} for optional sections) when absent."""
    return mapping(_get(data, key, "", default), key, ScenarioError, known)


def _get(data: dict, key: str, where: str, default: Any = ...) -> Any:
    if not isinstance(data, dict):
        raise ScenarioError(f"field '{where}' must be a mapping")
    if key not in data:
        if default is ...:
            raise ScenarioError(f"field '{where + '.' if where else ''}{key}' is missing")
        return default
    return data[key]


def _value(data: dict, key: str, where: str, bound: Bound, default: Any = ...) -> float:
    """The number at `where.key`, within `bound`."""
    return bound.check(_get(data, key, where, default), f"{where}.{key}" if where else key, ScenarioError)


def _on_grid(value: float, resolution: float, name: str) -> None:
    cells = value / resolution
    if abs(cells - round(cells)) > 1e-6:
        raise ScenarioError(f"field '{name}' = {value} is not a multiple of the resolution {resolution}")


def parse_scenario(data: Any, source: str = "") -> Scenario:
    """Validate a scenario mapping (as read from YAML) and build a Scenario: every section's keys known,
    every number within its field's range, the name non-empty."""
    data = mapping(data, "", ScenarioError, TOP_KEYS)
    name = schema_name(_get(data, "name", ""), "name", ScenarioError)
    unit = _get(data, "unit", "", "inch")
    if not isinstance(unit, str) or unit not in UNITS_TO_METRES:
        raise ScenarioError(f"field 'unit' must be one of {sorted(UNITS_TO_METRES)}, got {unit!r}")
    pallet = _section(data, "pallet", PALLET_KEYS)
    length = _value(pallet, "length", "pallet", POSITIVE)
    width = _value(pallet, "width", "pallet", POSITIVE)
    max_height = _value(pallet, "max_height", "pallet", POSITIVE)
    resolution = _value(pallet, "resolution", "pallet", Bound(0.0, min(length, width, max_height), low_open=True), 1.0)
    for value, field_name in ((length, "pallet.length"), (width, "pallet.width"), (max_height, "pallet.max_height")):
        _on_grid(value, resolution, field_name)
    cells = math.prod(round(value / resolution) for value in (length, width, max_height))
    if cells > MAX_GRID_CELLS:
        raise ScenarioError(f"the pallet grid would have {cells:,} cells (length x width x max_height / resolution^3), "
                            f"above the limit of {MAX_GRID_CELLS:,}")

    buffer_size = integer(_get(data, "buffer_size", ""), "buffer_size", ScenarioError, 1, MAX_BUFFER)

    orientations = _get(data, "orientations", "", "all")
    if orientations == "all":
        orientations = tuple(range(len(ORIENTATIONS)))
    elif orientations == "z_only":
        orientations = Z_ONLY_ORIENTATIONS
    elif isinstance(orientations, list) and orientations and all(
            isinstance(o, int) and not isinstance(o, bool) and 0 <= o < len(ORIENTATIONS) for o in orientations):
        orientations = tuple(sorted(set(orientations)))
    else:
        raise ScenarioError(f"field 'orientations' must be 'all', 'z_only' or a list of indices 0..5, "
                            f"got {orientations!r:.60}")

    raw_boxes = _get(data, "boxes", "")
    if not isinstance(raw_boxes, list) or not raw_boxes:
        raise ScenarioError("field 'boxes' must be a non-empty list")
    catalog, total, box_friction = [], 0, []
    for i, entry in enumerate(raw_boxes):
        where = f"boxes[{i}]"
        mapping(entry, where, ScenarioError, BOX_ENTRY_KEYS)
        size = _get(entry, "size", where)
        if not isinstance(size, list) or len(size) != 3:
            raise ScenarioError(f"field '{where}.size' must be a list of 3 numbers, got {size!r:.60}")
        size = tuple(POSITIVE.check(s, f"{where}.size", ScenarioError) for s in size)
        for s in size:
            _on_grid(s, resolution, f"{where}.size")
        density = _value(entry, "density", where, DENSITY)
        rigidity = _value(entry, "rigidity", where, RIGIDITY)
        count = integer(_get(entry, "count", where, 1), f"{where}.count", ScenarioError, 1, 10 ** 12)
        total += count
        if total > MAX_BOXES:
            raise ScenarioError(f"field '{where}.count': the scenario would hold {total:,} boxes, above the limit "
                                f"of {MAX_BOXES:,}")
        try:
            box = Box(size, density, rigidity)
        except PalletError as exc:
            raise ScenarioError(f"field '{where}': {exc}") from None
        if not any(_fits(box.oriented_size(o), (length, width, max_height)) for o in orientations):
            raise ScenarioError(f"field '{where}.size' = {list(size)} does not fit the pallet in any allowed orientation")
        if "friction" in entry:
            mu = _value(entry, "friction", where, FRICTION)
            if any(typed == box and other != mu for typed, other in box_friction):
                raise ScenarioError(f"field '{where}.friction': an earlier entry of the same box has another friction")
            box_friction.append((box, mu))
        catalog.append((box, count))

    noise = _noise(data, "noise", min(length, width))
    execution_noise = _noise(data, "execution_noise", min(length, width))
    stability = _section(data, "stability", STABILITY_KEYS)
    thresholds = Thresholds(_value(stability, "drift", "stability", Bound(0.0, max(length, width), low_open=True)),
                            _value(stability, "tilt_deg", "stability", TILT_DEG),
                            _value(stability, "sink", "stability", Bound(0.0, max_height, low_open=True)))
    physics = _section(data, "physics", PHYSICS_KEYS, {})
    friction, pallet_friction = _friction(physics)
    crush_data = mapping(_get(physics, "crush", "physics", {}), "physics.crush", ScenarioError, CRUSH_KEYS)
    defaults = CrushModel()
    crush = CrushModel(
        _value(crush_data, "coefficient_pa", "physics.crush", CRUSH_COEFFICIENT, defaults.coefficient_pa),
        _value(crush_data, "exponent", "physics.crush", CRUSH_EXPONENT, defaults.exponent),
        _value(crush_data, "travel", "physics.crush", Bound(0.0, max_height, low_open=True), defaults.travel),
        _value(crush_data, "max_travel_fraction", "physics.crush", TRAVEL_FRACTION, defaults.max_travel_fraction))
    episode = _section(data, "episode", EPISODE_KEYS, {})
    penalty = _value(episode, "empty_slot_penalty", "episode", EMPTY_SLOT_PENALTY, -1.0)
    arm = _arm(data, source, buffer_size, orientations)
    transport = _get(data, "transport", "", None)  # optional; when given, k is required
    transport_k = None if transport is None else _value(
        mapping(transport, "transport", ScenarioError, TRANSPORT_KEYS), "k", "transport", TRANSPORT_K)
    draw = _get(data, "catalog_draw", "", None)
    catalog_draw = None if draw is None else parse_catalog_draw(draw, (length, width, max_height), resolution)
    if catalog_draw is not None:  # the reference catalog's largest values are the scales drawn boxes are read on
        for key, drawn_high, reference in (("density", catalog_draw.density[1], max(b.density for b, _ in catalog)),
                                           ("rigidity", catalog_draw.rigidity[1], max(b.rigidity for b, _ in catalog))):
            if drawn_high > reference:
                raise ScenarioError(f"field 'catalog_draw.{key}': its high {drawn_high:g} is above the largest {key} of "
                                    f"'boxes' ({reference:g}), the reference catalog whose largest values are the "
                                    "scales every drawn box is read on; add a box that heavy or lower the range")
    scenario = Scenario(name=name, unit=unit, pallet_size=(length, width), max_height=max_height,
                        resolution=resolution, buffer_size=buffer_size, orientations=orientations,
                        catalog=tuple(catalog), noise=noise, thresholds=thresholds, crush=crush,
                        friction=friction, pallet_friction=pallet_friction, box_friction=tuple(box_friction),
                        empty_slot_penalty=penalty, source=source,
                        execution_noise=execution_noise, arm=arm, transport_k=transport_k,
                        catalog_draw=catalog_draw)
    if arm is not None:
        from pallet_suite.motion.geometry import CellGeometryError, check_cell_scale, load_cell_geometry

        try:
            check_cell_scale(load_cell_geometry(arm), scenario)
        except CellGeometryError as exc:
            raise ScenarioError(f"field 'arm': {exc}") from None
    return scenario


def _arm(data: dict, source: str, buffer_size: int, orientations: tuple[int, ...]) -> str | None:
    """The cell calibration the scenario's arm is described by (`arm:` a bundled calibration's name, or a
    file path relative to the scenario file), None without one. The name must resolve and the arm must
    be able to serve the scenario (its grid scale is checked against the file by `parse_scenario`)."""
    arm = _get(data, "arm", "", None)
    if arm is None:
        return None
    schema_name(arm, "arm", ScenarioError)
    if set(orientations) - set(Z_ONLY_ORIENTATIONS):
        raise ScenarioError("field 'arm': the arm's suction tool turns boxes about z only; set orientations: z_only")
    from pallet_suite.motion.geometry import CellGeometryError, calibration_path

    relative = Path(source).parent / arm if source and Path(arm).name != arm else None
    try:
        path = calibration_path(str(relative) if relative is not None and relative.is_file() else arm)
    except CellGeometryError as exc:
        raise ScenarioError(f"field 'arm': {exc}") from None
    return arm if path.parent == asset("calibration") else str(path.resolve())


def _friction(physics: dict) -> tuple[float, float]:
    """(box-box, box-pallet) coefficients of `physics.friction`: a mapping {box_box, box_pallet}, or a bare number.

    A bare number is the box faces' coefficient, as it always was: the pallet top then keeps its own
    PALLET_TOP_FRICTION and a box-pallet contact takes the larger of the two (MuJoCo's rule for geoms
    of equal priority). An absent `box_pallet` follows the same rule.
    """
    raw = _get(physics, "friction", "physics", 0.5)
    if not isinstance(raw, dict):
        friction = _value(physics, "friction", "physics", FRICTION)
        return friction, max(friction, PALLET_TOP_FRICTION)
    block = mapping(raw, "physics.friction", ScenarioError, FRICTION_KEYS)
    friction = _value(block, "box_box", "physics.friction", FRICTION, 0.5)
    return friction, _value(block, "box_pallet", "physics.friction", FRICTION, max(friction, PALLET_TOP_FRICTION))


def _noise(data: dict, key: str, side: float) -> Noise:
    """A noise block (`noise`: labelling; `execution_noise`: executed placements), zero when absent; the x-y
    standard deviation at most the pallet's shorter `side`."""
    block = _section(data, key, NOISE_KEYS, {})
    return Noise(_value(block, "xy_std", key, Bound(0.0, side), 0.0),
                 _value(block, "yaw_std_deg", key, YAW_STD_DEG, 0.0))


def _fits(size: tuple[float, float, float], space: tuple[float, float, float]) -> bool:
    return all(s <= limit + 1e-9 for s, limit in zip(size, space))
