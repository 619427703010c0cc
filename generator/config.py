"""Reading and validating simulation configs (TOML) into frozen parameter objects.

User-facing units (``rpm``, ``_mm``, ``_um``, ``_deg``, ``_gpa``) appear only here and are
converted to SI once. Every key is checked: an unknown key, a wrong type or an
out-of-range value raises :class:`ConfigError` naming the dotted key and what is accepted.
"""

from __future__ import annotations

import copy
import math
from importlib import resources
from pathlib import Path
from typing import Any

import tomllib
from rotorfault.configs import bundled

from .limits import config_spec, field_default, is_number, is_whole
from .physics.assembly import Housing, RotorModel
from .physics.bearing import RingTilt
from .physics.faults import DEFECT_KINDS, LocalDefect
from .physics.loads import ShaftMisalignment, Unbalance
from .physics.shaft import Disk, Material, ShaftElement
from .rig import HERTZ_BALL, HERTZ_ROLLER, BearingGeometry
from .spec import Faults, Operating, Rig, SimulationSpec, SolverSettings

MM, UM, DEG = 1e-3, 1e-6, math.pi / 180
_REQUIRED = object()


RPM_RANGE = (1, 100000)  # shaft speeds a run accepts (rpm)


class ConfigError(ValueError):
    """A config value is missing, unknown, mistyped or out of range."""


def reject_non_finite(data: Any, where: str = "") -> Any:
    """Refuse NaN and infinity anywhere in a config (TOML accepts ``nan``/``inf`` literals),
    naming the dotted key; returns ``data`` unchanged."""
    if isinstance(data, float) and not math.isfinite(data):
        raise ConfigError(f"{where or 'value'} = {data!r}: NaN and infinity are not accepted")
    if isinstance(data, dict):
        for k, v in data.items():
            reject_non_finite(v, f"{where}.{k}" if where else str(k))
    elif isinstance(data, (list, tuple)):
        for i, v in enumerate(data):
            reject_non_finite(v, f"{where}[{i}]")
    return data


def rig_presets() -> list[str]:
    """Names of the rig presets shipped in ``configs/rigs``."""
    return sorted(p.name[:-5] for p in resources.files("rotorfault.configs.rigs").iterdir()
                  if p.name.endswith(".toml"))


# keys a config that names a ``base`` replaces whole rather than merging into the base's: a rig
# is one preset or table, a bearing one geometry, the classes one set, and a window one form
# (samples or revolutions)
REPLACED_WHOLE = ("rig", "bearing", "classes", "window")


def load_toml(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict:
    """A config file as a dict. ``base = "NAME"`` (a bundled config) or ``"PATH"`` (relative to
    this file) starts it from another config: its tables merge key by key into the base's, except
    ``REPLACED_WHOLE``, so a config can say only where it differs (``configs/femto_25k6.toml``)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        data = reject_non_finite(tomllib.loads(p.read_text()))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text (TOML) file") from None
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    if "base" not in data:
        return data
    name = data.pop("base")
    base_path = _base_path(name, p)
    if base_path.resolve() in (*_seen, p.resolve()):
        raise ConfigError(f"{p}: base = {name!r} leads back to a config already on the way ({base_path})")
    base = load_toml(base_path, (*_seen, p.resolve()))
    rig = base.get("rig")
    if isinstance(rig, str) and rig not in rig_presets() and not Path(rig).is_absolute():
        base["rig"] = str(base_path.parent / rig)  # the base's rig file, read from the base's folder
    return _merged(base, data)


def _base_path(name: Any, config: Path) -> Path:
    """The file a ``base`` names: a path relative to ``config``'s folder, or a bundled config."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{config}: base must be a bundled config's name or a path, got {name!r}")
    local = config.parent / name
    if local.is_file():
        return local
    if (shipped := bundled(name)) is not None:
        return shipped
    raise ConfigError(f"{config}: base = {name!r} is neither a file beside it nor a bundled config")


def _merged(base: dict, over: dict, top: bool = True) -> dict:
    """``over`` merged into a copy of ``base``: tables key by key, everything else replaced."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not (top and key in REPLACED_WHOLE):
            out[key] = _merged(out[key], value, top=False)
        else:
            out[key] = copy.deepcopy(value)
    return out


def resolve_rig(value: Any, base_dir: Path | None = None) -> dict:
    """A rig given as a preset name, a path to a rig TOML, or an inline table -> dict."""
    if isinstance(value, dict):
        return copy.deepcopy(value)
    if not isinstance(value, str):
        raise ConfigError(f"rig must be a preset name, a path or a table, got {type(value).__name__}")
    if value in rig_presets():
        text = resources.files("rotorfault.configs.rigs").joinpath(f"{value}.toml").read_text()
        return tomllib.loads(text)
    path = Path(value)
    if base_dir is not None and not path.is_absolute() and not path.exists():
        path = base_dir / path
    if path.suffix == ".toml" and path.is_file():
        return load_toml(path)
    raise ConfigError(f"rig {value!r} is neither a preset ({', '.join(rig_presets())}) nor a rig TOML file")


# the keys of a bearing table that make its geometry: another bearing's geometry replaces them as a
# group (a ball count, diameters or raceway radii, contact angle, conformities, element and a Hertz
# constant are one bearing's; none of the rig's own is kept beside another's)
BEARING_GEOMETRY_KEYS = ("n_balls", "ball_diameter_mm", "pitch_diameter_mm", "inner_raceway_radius_mm",
                         "outer_raceway_radius_mm", "contact_angle_deg", "inner_conformity", "outer_conformity",
                         "element", "hertz_constant")


def with_bearing(rig: dict, bearing: Any) -> dict:
    """The resolved rig table ``rig`` with ``bearing`` at every bearing node instead of its own: a rig
    preset's name (that preset's bearing, whole) or a table of ``[rig.bearing]`` keys (user units).
    A table that gives any geometry key (``BEARING_GEOMETRY_KEYS``) replaces the rig's geometry as
    a group; the rest of the rig's bearing (clearance, width, material, roughness) stays where the
    table does not give it. Validated here, so that an error names ``bearing``, not the rig."""
    if isinstance(bearing, str):
        if bearing not in rig_presets():
            raise ConfigError(f"bearing {bearing!r} is not a rig preset ({', '.join(rig_presets())}); give the "
                              "bearing as a table of its keys instead, e.g. n_balls=8,ball_diameter_mm=6.75,"
                              "pitch_diameter_mm=28.5")
        table = copy.deepcopy(resolve_rig(bearing)["bearing"])
    elif isinstance(bearing, dict):
        if not bearing:
            raise ConfigError("bearing: an empty table (give n_balls, ball_diameter_mm, pitch_diameter_mm, ...)")
        own = rig.get("bearing", {}) if isinstance(rig.get("bearing"), dict) else {}
        if any(k in bearing for k in BEARING_GEOMETRY_KEYS):
            own = {k: v for k, v in own.items() if k not in BEARING_GEOMETRY_KEYS}
        table = {**copy.deepcopy(own), **copy.deepcopy(bearing)}
    else:
        raise ConfigError(f"bearing must be a rig preset's name or a table of bearing keys, got {bearing!r}")
    bearing_from(table, "bearing")
    out = copy.deepcopy(rig)
    out["bearing"] = table
    return out


def bearing_option(text: str) -> str | dict:
    """A bearing as given on the command line: ``KEY=VALUE,KEY=VALUE...`` (``[rig.bearing]`` keys,
    values as TOML literals) -> a table; anything else is a rig preset's name."""
    if "=" not in text:
        return text.strip()
    table = {}
    for item in text.split(","):
        key, sep, raw = item.partition("=")
        if not sep or not key.strip() or not raw.strip():
            raise ConfigError(f"--bearing: expected KEY=VALUE pairs separated by commas, got {item.strip()!r} in {text!r}")
        if key.strip() in table:
            raise ConfigError(f"--bearing: {key.strip()} given twice")
        table[key.strip()] = literal(raw.strip())
    return table


def literal(raw: str):
    """A value given on the command line: a TOML literal (true, 3, [500, 8000], "text"), else the text."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``dotted.key=value`` overrides (value parsed as a TOML literal, else string)."""
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set expects dotted.key=value, got {item!r}")
        key, raw = item.split("=", 1)
        value = literal(raw)
        node = data
        parts = key.strip().split(".")
        for p in parts[:-1]:
            if isinstance(node, list):
                node = node[_index(p, key, node)]
            else:
                node = node.setdefault(p, {})
            if not isinstance(node, (dict, list)):
                raise ConfigError(f"--set {key}: {p} is not a table")
        reject_non_finite(value, key.strip())
        if isinstance(node, list):
            node[_index(parts[-1], key, node)] = value
        else:
            node[parts[-1]] = value
    return data


def resolve_config(path: str | Path, overrides: list[str] = ()) -> dict:
    """Read a simulation config, inline its rig preset, apply overrides: the resolved dict."""
    data = load_toml(path)
    overrides = list(overrides)
    whole_rig = [o for o in overrides if o.split("=", 1)[0].strip() == "rig"]
    data = apply_overrides(data, whole_rig)  # swapping the rig comes before its own keys
    if "rig" not in data:
        raise ConfigError(f"{path}: missing key 'rig' (a preset: {', '.join(rig_presets())}, a path, or a table)")
    data["rig"] = resolve_rig(data["rig"], Path(path).parent)
    return apply_overrides(data, [o for o in overrides if o not in whole_rig])


def parse_simulation(data: dict) -> tuple[SimulationSpec, int]:
    """Resolved config dict -> (SimulationSpec, seed)."""
    reject_non_finite(data)
    top = _Section(data, "")
    rig = parse_rig(top.table("rig"), "rig")
    nb = len(rig.bearings)
    op_s = top.table("operating")
    rpm = op_s.num("rpm", check=lambda v: RPM_RANGE[0] <= v <= RPM_RANGE[1],
                   accepted=f"{RPM_RANGE[0]}-{RPM_RANGE[1]} rpm")
    operating = _build(
        Operating, "operating",
        speed=rpm * 2 * math.pi / 60,
        radial_load=op_s.num("radial_load_n", **config_spec(Operating, "radial_load")),
        radial_load_bearing=op_s.integer("load_bearing", 1, lambda v: 1 <= v <= nb, f"1-{nb}") - 1,
        radial_load_angle=op_s.num("load_angle_deg", field_default(Operating, "radial_load_angle") / DEG) * DEG,
        torque=op_s.num("torque_nm", **config_spec(Operating, "torque")),
        gravity=op_s.boolean("gravity", field_default(Operating, "gravity")),
        cage_slip=op_s.num("cage_slip", **config_spec(Operating, "cage_slip", unit="(fraction of the cage speed)")),
        slip_bandwidth=op_s.num("slip_bandwidth_hz", **config_spec(Operating, "slip_bandwidth")),
    )
    op_s.done()
    ms = top.table("measurement", {})
    sv = top.table("solver", {})
    solver = _build(SolverSettings, "measurement/solver",
                    fs=ms.num("fs_hz", **config_spec(SolverSettings, "fs")),
                    duration=ms.num("duration_s", **config_spec(SolverSettings, "duration")),
                    transient=ms.num("transient_s", **config_spec(SolverSettings, "transient")),
                    min_internal_rate=sv.num("internal_rate_hz", **config_spec(SolverSettings, "min_internal_rate")),
                    modal_cutoff=sv.num("modal_cutoff_hz", None),
                    newton_tol=sv.num("newton_tol_m", **config_spec(SolverSettings, "newton_tol")))
    ms.done()
    sv.done()
    defects = []
    for i, d in enumerate(top.array("defects", [])):
        s = _Section(d, f"defects[{i}]")
        kind = s.string("kind", choices=DEFECT_KINDS)
        defects.append(_build(
            LocalDefect, s.path, kind=kind,
            bearing=s.integer("bearing", 1, lambda v: 1 <= v <= nb, f"1-{nb}") - 1,
            length=s.num("length_mm", **config_spec(LocalDefect, "length", MM, "mm")) * MM,
            depth=s.num("depth_mm", **config_spec(LocalDefect, "depth", MM, "mm")) * MM,
            edge_radius=s.num("edge_radius_mm", **config_spec(LocalDefect, "edge_radius", MM, "mm")) * MM,
            angle=s.num("angle_deg", field_default(LocalDefect, "angle") / DEG) * DEG,
            roughness_rms=s.num("roughness_um", **config_spec(LocalDefect, "roughness_rms", UM, "um")) * UM,
            roughness_correlation=s.num("roughness_correlation_mm",
                                        **config_spec(LocalDefect, "roughness_correlation", MM, "mm")) * MM,
            ball_index=s.integer("ball", **config_spec(LocalDefect, "ball_index")),
            track_fraction=s.num("track_fraction", **config_spec(LocalDefect, "track_fraction")),
        ))
        s.done()
    tilts = [RingTilt() for _ in range(nb)]
    for i, t in enumerate(top.array("tilts", [])):
        s = _Section(t, f"tilts[{i}]")
        b = s.integer("bearing", 1, lambda v: 1 <= v <= nb, f"1-{nb}") - 1
        tilts[b] = _build(RingTilt, s.path, **{k: s.num(f"{k}_deg", 0.0) * DEG
                                               for k in ("inner_x", "inner_y", "outer_x", "outer_y")})
        s.done()
    mis = None
    top.used.add("misalignment")  # accepted even where absent: an unknown key's hint lists it
    if "misalignment" in data:
        s = top.table("misalignment")
        mis = _build(ShaftMisalignment, "misalignment",
                     bearing=s.integer("bearing", 1, lambda v: 1 <= v <= nb, f"1-{nb}") - 1,
                     angle=s.num("angle_deg", check=lambda v: 0 <= v <= 2, accepted="0-2 deg") * DEG,
                     torque=operating.torque,
                     harmonic_weights=tuple(s.num_list("harmonic_weights", [1.0, 1.0, 1.0, 1.0])))
        s.done()
    seed = top.integer("seed", 0, lambda v: v >= 0, ">= 0")
    top.done()
    faults = Faults(tuple(defects), tuple(tilts), mis)
    return _build(SimulationSpec, "config", rig=rig, operating=operating, faults=faults, solver=solver), seed


def rig_from(value: Any, base_dir: Path | None = None) -> Rig:
    """A rig (preset name, rig TOML path, or table) parsed and validated: the public way in."""
    return parse_rig(_Section(resolve_rig(value, base_dir), "rig"), "rig")


def bearing_from(table: dict, path: str = "bearing") -> BearingGeometry:
    """A bearing table (user units) parsed and validated, unknown keys refused."""
    s = _Section(table, path)
    geom = _parse_bearing(s, path)
    s.done()
    return geom


def parse_rig(s: _Section, path: str = "rig") -> Rig:
    """Rig table (user units) -> Rig (SI)."""
    name = s.string("name", "custom")
    s.string("description", "")
    shaft_s = s.table("shaft")
    n_el = shaft_s.integer("n_elements", 10, lambda v: 2 <= v <= 200, "2-200")
    length = shaft_s.num("length_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM
    dia = shaft_s.value("diameter_mm")
    if isinstance(dia, list):
        if len(dia) != n_el or not all(is_number(v) and v > 0 for v in dia):
            raise ConfigError(f"{path}.shaft.diameter_mm: a list needs {n_el} positive numbers (one per element)")
        diameters = [float(v) * MM for v in dia]
    elif is_number(dia) and dia > 0:
        diameters = [float(dia) * MM] * n_el
    else:
        raise ConfigError(f"{path}.shaft.diameter_mm must be a positive number or a list of {n_el}")
    material = _build(Material, f"{path}.shaft",
                      youngs_modulus=shaft_s.num("youngs_modulus_gpa",
                                                 **config_spec(Material, "youngs_modulus", 1e9, "GPa")) * 1e9,
                      poisson_ratio=shaft_s.num("poisson_ratio", **config_spec(Material, "poisson_ratio")),
                      density=shaft_s.num("density_kg_m3", **config_spec(Material, "density")))
    elements = tuple(ShaftElement(length / n_el, d, material) for d in diameters)
    nodes = shaft_s.int_list("bearing_nodes")
    for nd in nodes:
        if not 0 <= nd <= n_el:
            raise ConfigError(f"{path}.shaft.bearing_nodes: node {nd} outside 0..{n_el}")
    disks = []
    for i, d in enumerate(shaft_s.array("disks", [])):
        ds = _Section(d, f"{path}.shaft.disks[{i}]")
        node = ds.integer("node", check=lambda v: 0 <= v <= n_el, accepted=f"0..{n_el}")
        disks.append(Disk.solid(node, ds.num("mass_kg", check=lambda v: v >= 0, accepted=">= 0 kg"),
                                ds.num("diameter_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM,
                                ds.num("thickness_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM))
        ds.done()
    alpha = shaft_s.num("rayleigh_alpha", **config_spec(RotorModel, "rayleigh_alpha"))
    beta = shaft_s.num("rayleigh_beta", **config_spec(RotorModel, "rayleigh_beta"))
    shaft_s.done()

    bearing_s = s.table("bearing")
    geometry = _parse_bearing(bearing_s, f"{path}.bearing")
    bearing_s.done()
    hs = s.table("housing")
    housing = _build(Housing, f"{path}.housing",
                     mass=hs.num("mass_kg", **config_spec(Housing, "mass", required=True)),
                     stiffness=hs.num("stiffness_n_m", **config_spec(Housing, "stiffness", required=True)),
                     damping=hs.num("damping_n_s_m", **config_spec(Housing, "damping", required=True)))
    hs.done()
    ring = s.num("ring_damping_n_s_m", **config_spec(RotorModel, "ring_damping"))
    unb = None
    if "unbalance" in s.data:
        us = s.table("unbalance")
        unb = Unbalance(us.integer("node", check=lambda v: 0 <= v <= n_el, accepted=f"0..{n_el}"),
                        us.num("amount_kg_m", check=lambda v: v >= 0, accepted=">= 0 kg m"),
                        us.num("phase_deg", 0.0) * DEG)
        us.done()
    s.done()
    rotor = _build(RotorModel, path, elements=elements, disks=tuple(disks), bearing_nodes=tuple(nodes),
                   housings=tuple(housing for _ in nodes), ring_damping=ring,
                   rayleigh_alpha=alpha, rayleigh_beta=beta)
    return _build(Rig, path, name=name, bearings=tuple(geometry for _ in nodes), rotor=rotor, unbalance=unb)


def _parse_bearing(b: _Section, path: str) -> BearingGeometry:
    G = BearingGeometry  # defaults and ranges: the dataclass's own (limits.config_spec)
    common = {
        "contact_angle": b.num("contact_angle_deg", **config_spec(G, "contact_angle", DEG, "deg")) * DEG,
        "inner_conformity": b.num("inner_conformity", **config_spec(G, "inner_conformity")),
        "outer_conformity": b.num("outer_conformity", **config_spec(G, "outer_conformity")),
        "width": b.num("width_mm", **config_spec(G, "width", MM, "mm")) * MM,
        "youngs_modulus": b.num("youngs_modulus_gpa", **config_spec(G, "youngs_modulus", 1e9, "GPa")) * 1e9,
        "poisson_ratio": b.num("poisson_ratio", **config_spec(G, "poisson_ratio")),
        "hertz_exponent": {"ball": HERTZ_BALL, "roller": HERTZ_ROLLER}[
            b.string("element", "ball", choices=("ball", "roller"))],
        "hertz_constant_override": b.num("hertz_constant", **config_spec(G, "hertz_constant_override")),
        "race_roughness": b.num("race_roughness_um", **config_spec(G, "race_roughness", UM, "um")) * UM,
    }
    n_balls = b.integer("n_balls", check=lambda v: v >= 3, accepted=">= 3")
    clearance = b.num("radial_clearance_um", field_default(G, "radial_clearance") / UM) * UM
    if "inner_raceway_radius_mm" in b.data or "outer_raceway_radius_mm" in b.data:
        ri = b.num("inner_raceway_radius_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM
        ro = b.num("outer_raceway_radius_mm", check=lambda v: v > ri / MM, accepted="> inner radius") * MM
        return _build(BearingGeometry.from_raceway_radii, path, n_balls=n_balls, inner_raceway_radius=ri,
                      outer_raceway_radius=ro, radial_clearance=clearance, **common)
    return _build(BearingGeometry, path, n_balls=n_balls,
                  ball_diameter=b.num("ball_diameter_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM,
                  pitch_diameter=b.num("pitch_diameter_mm", check=lambda v: v > 0, accepted="> 0 mm") * MM,
                  radial_clearance=clearance, **common)


def _build(factory, path, **kw):
    try:
        return factory(**kw)
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{path or 'config'}: {exc}") from None


def _index(p: str, key: str, node: list) -> int:
    """``p`` as an index into the list ``node``, or an error naming the ``--set`` key."""
    try:
        i = int(p)
    except ValueError:
        raise ConfigError(f"--set {key}: {p!r} is not a list index") from None
    if not -len(node) <= i < len(node):
        raise ConfigError(f"--set {key}: index {i} is out of range (the list has {len(node)} items)")
    return i


class _Section:
    """One TOML table being read: typed getters, then ``done()`` rejects unknown keys."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise ConfigError(f"{path or 'config'} must be a table, got {type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def _key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def value(self, key, default=_REQUIRED):
        self.used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise ConfigError(f"missing key {self._key(key)}")
            return default
        return self.data[key]

    def num(self, key, default=_REQUIRED, check=None, accepted=""):
        v = self.value(key, default)
        if v is None:
            return None
        if not is_number(v):
            raise ConfigError(f"{self._key(key)} must be a number, got {v!r}")
        if not math.isfinite(v) or (check is not None and not check(v)):
            raise ConfigError(f"{self._key(key)} = {v!r} is out of range (accepted: {accepted})")
        return float(v)

    def integer(self, key, default=_REQUIRED, check=None, accepted=""):
        v = self.value(key, default)
        if not is_whole(v):
            raise ConfigError(f"{self._key(key)} must be an integer, got {v!r}")
        if check is not None and not check(v):
            raise ConfigError(f"{self._key(key)} = {v!r} is out of range (accepted: {accepted})")
        return int(v)  # a numpy integer from a dict config stays out of specs and JSON

    def boolean(self, key, default=_REQUIRED):
        v = self.value(key, default)
        if not isinstance(v, bool):
            raise ConfigError(f"{self._key(key)} must be true or false, got {v!r}")
        return v

    def string(self, key, default=_REQUIRED, choices=None):
        v = self.value(key, default)
        if not isinstance(v, str):
            raise ConfigError(f"{self._key(key)} must be a string, got {v!r}")
        if choices is not None and v not in choices:
            raise ConfigError(f"{self._key(key)} = {v!r} is not one of: {', '.join(choices)}")
        return v

    def num_list(self, key, default=_REQUIRED):
        v = self.value(key, default)
        if not isinstance(v, list) or not all(is_number(x) for x in v):
            raise ConfigError(f"{self._key(key)} must be a list of numbers, got {v!r}")
        return [float(x) for x in v]

    def int_list(self, key, default=_REQUIRED):
        v = self.value(key, default)
        if not isinstance(v, list) or not all(is_whole(x) for x in v):
            raise ConfigError(f"{self._key(key)} must be a list of integers, got {v!r}")
        return [int(x) for x in v]

    def table(self, key, default=_REQUIRED) -> _Section:
        return _Section(self.value(key, default), self._key(key))

    def array(self, key, default=_REQUIRED) -> list:
        v = self.value(key, default)
        if not isinstance(v, list):
            raise ConfigError(f"{self._key(key)} must be an array of tables ([[{key}]])")
        return v

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ConfigError(f"unknown key {self._key(unknown[0])} (accepted here: {', '.join(sorted(self.used))})")
