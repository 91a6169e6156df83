"""The one configuration schema and reader of every command.

A configuration describes the rig (plant, friction, instruments, sample time), what the
controller is told (``[nominal]``: the nominal or identified plant and friction), the
controller, the reference of a run, the design rules, the uncertainty box, the analysis and
the gain-table grid::

    name = "my_stage"
    duration = 1.0                 # s (simulate)
    seed = 1
    [rig]
    sample_time = 2e-4             # s
    [rig.plant]
    kind = "linear_stage"          # | "ball_screw_two_mass" | "ball_screw_reduced" | "state_space"
    mass = 2.5                     # the family's fields, SI
    force_constant = 8.0
    [rig.friction]
    model = "lugre"                # | "dahl" | "gms"; then that model's parameters
    sigma0 = 2.0e6
    ...
    [rig.instruments]              # quantization [m], noise_std [m], delay, u_max [V], seed
    [rig.effects]                  # what the controller's model lacks, each 0 = off:
                                   #   position_friction_amplitude [-], _period [m],
                                   #   drift_amplitude [-], drift_period [s], payload_kg [kg],
                                   #   amplifier_gain_error [-] (smcdesign.rig.effects)
    [nominal]                      # plant fields of the rig's kind that the controller is told,
    mass = 2.3                     #   or inertia = ... (rigid inertia, kg or kg·m²)
    [nominal.friction]             # the controller's friction model
    [controller]                   # kind = "vgsmc" | "smc" | "pid"; then that kind's options
    [reference]                    # kind = "sine" | "step" | "scurve" | "sequence"
    [design]  [uncertainty]  [analysis]  [grid]

**Fallback.** Tables a file omits come from the bundled default (``smcdesign/data/
default.toml``, the paper's rig), table by table — except that a file with its own
``[rig.plant]`` and no ``[nominal]`` tells the controller that plant (no hidden paper
numbers), likewise ``[rig.friction]`` for ``[nominal.friction]``, gets an empty
``[uncertainty]`` box (the default box is in the ball screw's torque units), no
``[rig.effects]`` unless it gives its own (the default's are the paper rig's), and, without
its own ``[controller]``, the default controller with velocity by first difference (the
default Kalman tuning is in the ball screw's units too).

**Strict.** Unknown tables and keys are a :class:`~smcdesign.errors.ConfigError` naming the
file, the table and the key; numbers refuse booleans and strings, booleans refuse strings.

**Old files.** The former ``testbed.toml`` (``[sampling]``, ``[true.mech]``, ...) and
``study.toml`` (``[study]``, ``[plant]``, ``[friction.true]``, ...) schemas still load: they
are translated to this one (:func:`translate_legacy`), and :attr:`Config.legacy` says which.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from smcdesign._core.tomlconfig import Table, read_toml
from smcdesign.controllers.registry import REQUIRED
from smcdesign.errors import ConfigError
from smcdesign.friction import FrictionModel, friction_from_dict
from smcdesign.plants import PLANTS, PlantModel, plant_from_dict
from smcdesign.sim.closedloop import Instruments
from smcdesign.sim.references import Reference, reference_from_dict

__all__ = [
    "Config",
    "load_config",
    "config_from_dict",
    "default_config_path",
    "translate_legacy",
    "CONTROLLER_KINDS",
    "CONTEXT_NUMBERS",
    "TOP_LEVEL",
]

#: Top-level scalars and tables of the schema.
TOP_LEVEL = ("name", "duration", "seed", "rig", "nominal", "controller", "reference",
             "design", "uncertainty", "analysis", "grid")

#: Controller kinds the schema accepts (built by :mod:`smcdesign.controllers.registry`).
CONTROLLER_KINDS = ("vgsmc", "smc", "pid")

#: ``[controller]`` keys that set the design values every controller kind is built with
#: (:class:`~smcdesign.controllers.registry.ControllerContext`): unit, strictly positive.
CONTEXT_NUMBERS = {"lam": ("1/s", True), "eta": ("V", False), "phi": ("drive units/s", False),
                   "kalman_process_noise": ("N or N·m", True),
                   "kalman_measurement_noise": ("m", True),
                   "kalman_disturbance_noise": ("N or N·m per sample", False)}


def _controller_table(t: Table) -> dict[str, Any]:
    """``kind``, the context's design values and that kind's own options (declared by the
    controller kind in :data:`smcdesign.controllers.registry.CONTROLLERS`), each type-checked
    before anything runs; unknown keys refused."""
    from smcdesign.controllers.registry import controller_options

    kind = t.choice("kind", "vgsmc", CONTROLLER_KINDS)
    options = {o.name: o for o in controller_options(kind)}
    out: dict[str, Any] = {"kind": kind}
    for key in list(t.data):
        if key == "kind":
            continue
        if key in CONTEXT_NUMBERS:
            unit, pos = CONTEXT_NUMBERS[key]
            out[key] = t.number(key, None, unit, positive=pos, nonneg=not pos)
        elif key == "kalman":
            out[key] = t.boolean(key, False)
        elif key == "name" and key in options:  # names the exported C function: identifier
            out[key] = t.name_string(key, kind)
        elif key in options:
            try:
                out[key] = options[key].check(kind, t.get(key))
            except ValueError as exc:
                raise ConfigError(f"{t.where(key)}: {exc}") from None
    missing = [o.name for o in options.values() if o.default is REQUIRED and o.name not in out]
    if missing:
        raise ConfigError(f"{t.where(missing[0])}: missing (required for kind = {kind!r})")
    t.finish()
    return out


def default_config_path() -> Path:
    """Path of the bundled default configuration (the paper's rig)."""
    return Path(str(resources.files("smcdesign") / "data" / "default.toml"))


@dataclass(frozen=True)
class Config:
    """A parsed, validated configuration (see module docstring).

    Attributes
    ----------
    source : str
        File the configuration came from (``"<dict>"`` for :func:`config_from_dict`).
    name : str
        Name of the configuration (reports, exported code).
    duration : float
        Length of one run [s].
    seed : int or None
        Noise seed of a run (``None``: the instruments' seed).
    sample_time : float
        Control sample period [s].
    plant : PlantModel
        The rig's ("true") plant: ``[rig.plant]`` with ``[rig.friction]`` and the
        ``[rig.effects]`` applied (:meth:`smcdesign.rig.RigEffects.apply`).
    instruments : Instruments
        Measurement and actuation chain.
    nominal_plant : PlantModel
        What the controller is told: nominal plant and friction.
    controller : dict
        ``kind`` and the options of that controller kind.
    reference : Reference
        Reference of a run (of the measured position) [m].
    tables : dict
        The effective tables (after fallback and translation), new schema.
    legacy : str or None
        ``"testbed"`` or ``"study"`` when the file used a former schema.
    effects : RigEffects or None
        The ``[rig.effects]`` (:class:`smcdesign.rig.RigEffects`; ``None`` only for a
        Config built by hand: no effects).
    base_plant : PlantModel or None
        ``[rig.plant]`` with ``[rig.friction]``, before the effects (``None``: same as
        :attr:`plant`).
    """

    source: str
    name: str
    duration: float
    seed: int | None
    sample_time: float
    plant: PlantModel
    instruments: Instruments
    nominal_plant: PlantModel
    controller: dict[str, Any]
    reference: Reference
    tables: dict[str, Any] = field(repr=False)
    legacy: str | None = None
    effects: Any = None
    base_plant: PlantModel | None = field(default=None, repr=False)

    @property
    def friction(self) -> FrictionModel | None:
        """The rig's friction model."""
        return self.plant.friction

    @property
    def nominal_friction(self) -> FrictionModel | None:
        """The controller's friction model."""
        return self.nominal_plant.friction

    def table(self, name: str) -> Table:
        """A fresh reader of one effective table (``"design"``, ``"grid"``, ...)."""
        return Table(self.source, name, self.tables.get(name, {}))

    def parameter_hash(self) -> str:
        """sha256 of the canonical JSON of the rig and nominal tables (what determines the
        physics the design and the exported code were made for)."""
        keys = ("rig", "nominal")
        blob = json.dumps({k: self.tables.get(k) for k in keys}, sort_keys=True,
                          separators=(",", ":"), default=str)
        return hashlib.sha256(blob.encode("utf-8")).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """The effective configuration (new schema) as plain data."""
        return copy.deepcopy(self.tables)


# ------------------------------------------------------------------------------------------
# legacy schemas
# ------------------------------------------------------------------------------------------
def _legacy_kind(raw: Mapping[str, Any]) -> str | None:
    if "rig" in raw:
        return None
    if "true" in raw or "sampling" in raw:
        return "testbed"
    if "study" in raw or ("friction" in raw and isinstance(raw.get("friction"), Mapping)
                          and ("true" in raw["friction"] or "nominal" in raw["friction"])):
        return "study"
    return None


def translate_legacy(raw: Mapping[str, Any], source: str) -> tuple[dict[str, Any], str | None]:
    """Translate a former ``testbed.toml`` or ``study.toml`` into the one schema.

    Returns ``(tables, kind)`` with ``kind`` ``"testbed"``, ``"study"`` or ``None`` (already
    the new schema). Unknown tables of a legacy file raise :class:`ConfigError` naming them
    and the new table they belong in.
    """
    kind = _legacy_kind(raw)
    if kind is None:
        return dict(raw), None
    out: dict[str, Any] = {}
    if kind == "testbed":
        known = {"sampling", "true", "instruments", "nominal", "controller"}
        extra = sorted(set(raw) - known)
        if extra:
            raise ConfigError(f"{source}: unknown table(s) of a testbed file: {', '.join(extra)}"
                              " (this file uses the former testbed schema; see "
                              "smcdesign/data/default.toml for the one schema)")
        samp = Table(source, "sampling", raw.get("sampling", {}))
        out["rig"] = {"sample_time": samp.get("T", 2e-4)}
        samp.finish()
        true = Table(source, "true", raw.get("true", {}))
        out["rig"]["plant"] = {"kind": "ball_screw_two_mass", **dict(true.get("mech", {}))}
        out["rig"]["friction"] = {"model": "lugre", **dict(true.get("friction", {}))}
        true.finish()
        if "instruments" in raw:
            out["rig"]["instruments"] = dict(raw["instruments"])
        if "nominal" in raw:
            nom = Table(source, "nominal", raw["nominal"])
            d: dict[str, Any] = {}
            if nom.has("j_hat"):
                d["inertia"] = nom.get("j_hat")
            if nom.has("k_u"):
                d["k_u"] = nom.get("k_u")
            if nom.has("friction"):
                d["friction"] = {"model": "lugre", **dict(nom.get("friction"))}
            nom.finish()
            out["nominal"] = d
        if "controller" in raw:
            out["controller"] = {"kind": "vgsmc", "pairing": "causal", "kalman": True,
                                 **dict(raw["controller"])}
        return out, kind
    known = {"study", "plant", "friction", "instruments", "controller", "design",
             "uncertainty", "analysis", "grid"}
    extra = sorted(set(raw) - known)
    if extra:
        raise ConfigError(f"{source}: unknown table(s): {', '.join(extra)}")
    st = Table(source, "study", raw.get("study", {}))
    if st.has("name"):
        out["name"] = st.get("name")
    rig: dict[str, Any] = {}
    if st.has("sample_time"):
        rig["sample_time"] = st.get("sample_time")
    st.finish()
    plant = dict(raw.get("plant", {})) if isinstance(raw.get("plant", {}), Mapping) else \
        raw.get("plant")
    if not isinstance(plant, Mapping):
        raise ConfigError(f"{source}: [plant] must be a table, got {type(plant).__name__}")
    fr = raw.get("friction")
    if not isinstance(fr, Mapping):
        raise ConfigError(f"{source}: [friction] missing: needs [friction.true] and "
                          "[friction.nominal]")
    extra = sorted(set(fr) - {"true", "nominal"})
    if extra:
        raise ConfigError(f"{source}: [friction] unknown key(s): {', '.join(extra)}")
    for sub in ("true", "nominal"):
        if sub not in fr:
            raise ConfigError(f"{source}: [friction.{sub}] missing")
        if not isinstance(fr[sub], Mapping):
            raise ConfigError(f"{source}: [friction.{sub}] must be a table, got "
                              f"{type(fr[sub]).__name__}")
    # the study's plant fields fall back to Table 1 (BallScrewParams defaults)
    rig["plant"] = {"kind": "ball_screw_two_mass", **plant}
    rig["friction"] = {"model": "lugre", **dict(fr["true"])}
    ins = dict(raw.get("instruments", {})) if isinstance(raw.get("instruments", {}),
                                                          Mapping) else raw["instruments"]
    ctl = raw.get("controller", {})
    if not isinstance(ctl, Mapping):
        raise ConfigError(f"{source}: [controller] must be a table, got {type(ctl).__name__}")
    ctl = dict(ctl)
    if "u_max" in ctl and isinstance(ins, dict) and "u_max" not in ins:
        ins["u_max"] = ctl["u_max"]
    ctl.pop("u_max", None)
    gain = ctl.pop("gain", "variable")
    if gain not in ("variable", "fixed"):
        raise ConfigError(f"{source}: [controller] gain: must be one of ['variable', 'fixed'], "
                          f"got {gain!r}")
    out["controller"] = {"kind": "vgsmc" if gain == "variable" else "smc", **ctl}
    if "u_max" not in ins and "u_max" in plant:
        ins["u_max"] = plant["u_max"]
    rig["instruments"] = ins
    out["rig"] = rig
    out["nominal"] = {**{k: v for k, v in plant.items()},
                      "friction": {"model": "lugre", **dict(fr["nominal"])}}
    for key in ("design", "uncertainty", "analysis", "grid"):
        if key in raw:
            out[key] = raw[key]
    return out, kind


# ------------------------------------------------------------------------------------------
# fallback
# ------------------------------------------------------------------------------------------
def _merge(user: Mapping[str, Any], default: Mapping[str, Any]) -> dict[str, Any]:
    """Table-by-table fallback (module docstring)."""
    out: dict[str, Any] = {}
    for k in ("name", "duration", "seed"):
        if k in user:
            out[k] = user[k]
        elif k in default:
            out[k] = default[k]
    for k in user:
        if k not in TOP_LEVEL:
            out[k] = user[k]  # reported as unknown by the reader
    urig = user.get("rig", {})
    drig = default["rig"]
    if not isinstance(urig, Mapping):
        out["rig"] = urig  # reported by the reader
    else:
        rig: dict[str, Any] = {}
        for k, v in urig.items():
            rig[k] = v
        for k in ("sample_time", "plant", "friction", "instruments"):
            if k not in rig:
                rig[k] = copy.deepcopy(drig[k])
        out["rig"] = rig
    own_plant = isinstance(urig, Mapping) and "plant" in urig
    own_friction = isinstance(urig, Mapping) and "friction" in urig
    if isinstance(urig, Mapping) and "effects" not in urig and "effects" in drig \
            and not (own_plant or own_friction):
        out["rig"]["effects"] = copy.deepcopy(drig["effects"])  # a rig of its own: none
    if "nominal" in user:
        nom = user["nominal"]
        if isinstance(nom, Mapping) and "friction" not in nom:
            nom = dict(nom)
            nom["friction"] = copy.deepcopy(
                out["rig"]["friction"] if own_friction else default["nominal"]["friction"]
            )
        out["nominal"] = nom
    elif own_plant or own_friction:
        dn = default["nominal"]
        nom = {} if own_plant else {k: v for k, v in dn.items() if k != "friction"}
        nom["friction"] = copy.deepcopy(out["rig"]["friction"] if own_friction
                                        else dn["friction"])
        out["nominal"] = nom
    else:
        out["nominal"] = copy.deepcopy(default["nominal"])
    for k in ("controller", "reference", "design", "analysis", "grid"):
        out[k] = user[k] if k in user else copy.deepcopy(default[k])
    if (own_plant or own_friction) and "controller" not in user:
        # the default's Kalman tuning is in the ball screw's units: first differences instead
        out["controller"] = {k: v for k, v in out["controller"].items()
                             if not k.startswith("kalman")}
        out["controller"]["kalman"] = False
    if "uncertainty" in user:
        out["uncertainty"] = user["uncertainty"]
    else:
        out["uncertainty"] = {} if own_plant or own_friction else copy.deepcopy(
            default["uncertainty"])
    return out


# ------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------
def _friction(src: str, name: str, data: Any) -> FrictionModel:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: [{name}] must be a table, got {type(data).__name__}")
    try:
        return friction_from_dict(data)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{src}: [{name}] {exc}") from None


def _plant(src: str, name: str, data: Any, friction: FrictionModel) -> PlantModel:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: [{name}] must be a table, got {type(data).__name__}")
    if "kind" not in data:
        raise ConfigError(f"{src}: [{name}] kind: missing (one of {sorted(PLANTS)})")
    try:
        return plant_from_dict(data, friction)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{src}: [{name}] {exc}") from None


def _nominal(src: str, data: Any, rig_plant_table: Mapping[str, Any],
             friction: FrictionModel) -> PlantModel:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: [nominal] must be a table, got {type(data).__name__}")
    fields = {k: v for k, v in data.items() if k not in ("friction", "inertia")}
    if "kind" in fields:
        raise ConfigError(f"{src}: [nominal] kind: the nominal plant has the rig's kind "
                          f"({rig_plant_table.get('kind')!r}); give only its fields")
    table = {**rig_plant_table, **fields}
    plant = _plant(src, "nominal", table, friction)
    if "inertia" in data:
        t = Table(src, "nominal", data)
        J = t.number("inertia", None, "kg or kg·m²", positive=True)
        try:
            plant = plant.with_rigid_inertia(J)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{src}: [nominal] inertia: {exc}") from None
    return plant


def _instruments(t: Table, u_max_default: float) -> Instruments:
    ins = Instruments(
        quantization=t.number("quantization", 0.0, "m", nonneg=True),
        noise_std=t.number("noise_std", 0.0, "m", nonneg=True),
        delay=t.integer("delay", 1, minimum=0, maximum=1),
        u_max=t.number("u_max", u_max_default, "V", positive=True),
        seed=t.integer("seed", 0),
    )
    t.finish()
    return ins


def config_from_dict(raw: Mapping[str, Any], source: str = "<dict>", *,
                     defaults: Mapping[str, Any] | None = None) -> Config:
    """Validate a parsed configuration (new or former schema) with table fallback.

    Parameters
    ----------
    raw : mapping
        The parsed TOML.
    source : str
        File name for messages.
    defaults : mapping, optional
        Tables to fall back to (default: the bundled default configuration).
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: a configuration must be a table, got {type(raw).__name__}")
    tables, legacy = translate_legacy(raw, source)
    if defaults is None:
        defaults = read_toml(default_config_path())
    try:
        return _read(tables, legacy, source, defaults)
    except ConfigError as exc:
        if legacy is None:
            raise
        raise ConfigError(f"{exc} (the file uses the former {legacy} schema, read as the one "
                          f"schema: {_LEGACY_NAMES[legacy]})") from None


#: How the tables of the former schemas are named in the one schema (for messages).
_LEGACY_NAMES = {
    "testbed": "[sampling] T -> [rig] sample_time, [true.mech] -> [rig.plant], "
               "[true.friction] -> [rig.friction], [instruments] -> [rig.instruments], "
               "[nominal] j_hat -> [nominal] inertia",
    "study": "[study] sample_time -> [rig] sample_time, [plant] -> [rig.plant] and [nominal], "
             "[friction.true] -> [rig.friction], [friction.nominal] -> [nominal.friction], "
             "[instruments] -> [rig.instruments], [controller] gain -> [controller] kind",
}


def _read(tables: Mapping[str, Any], legacy: str | None, source: str,
          defaults: Mapping[str, Any]) -> Config:
    merged = _merge(tables, defaults)
    top = Table(source, "", merged)
    name = top.name_string("name", "config")
    duration = top.number("duration", 1.0, "s", positive=True)
    seed_raw = top.get("seed", None)
    seed = None if seed_raw is None else top.integer("seed", None)
    rig = top.sub("rig", required=True)
    T = rig.number("sample_time", None, "s", positive=True)
    if T > 1.0:
        raise ConfigError(f"{rig.where('sample_time')}: must be <= 1 s, got {T!r}")
    max_samples = 10_000_000
    if duration / T > max_samples:
        raise ConfigError(
            f"{source}: duration = {duration!r} s at sample_time = {T!r} s is "
            f"{duration / T:.3g} samples; the limit of one run is {max_samples}"
        )
    from smcdesign.rig.effects import RigEffects

    fr_true = _friction(source, "rig.friction", rig.get("friction"))
    plant_table = rig.get("plant")
    base_plant = _plant(source, "rig.plant", plant_table, fr_true)
    effects = RigEffects.from_table(rig.sub("effects"))
    try:
        plant = effects.apply(base_plant)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [rig.effects] {exc}") from None
    instruments = _instruments(rig.sub("instruments"), plant.u_max)
    rig.finish()
    nom_raw = top.get("nominal")
    if not isinstance(nom_raw, Mapping):
        raise ConfigError(f"{source}: [nominal] must be a table, got {type(nom_raw).__name__}")
    fr_nom = _friction(source, "nominal.friction", nom_raw.get("friction"))
    nominal = _nominal(source, nom_raw, plant_table, fr_nom)
    controller = _controller_table(top.sub("controller"))
    ref_raw = top.get("reference")
    try:
        reference = reference_from_dict(ref_raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [reference] {exc}") from None
    for key in ("design", "uncertainty", "analysis", "grid"):
        v = top.get(key)
        if not isinstance(v, Mapping):
            raise ConfigError(f"{source}: [{key}] must be a table, got {type(v).__name__}")
    top.finish()
    return Config(
        source=source, name=name, duration=duration, seed=seed, sample_time=T, plant=plant,
        instruments=instruments, nominal_plant=nominal, controller=controller,
        reference=reference, tables=dict(merged), legacy=legacy, effects=effects,
        base_plant=base_plant,
    )


def load_config(path: str | Path | None = None) -> Config:
    """Read and validate a configuration file (default: the bundled one).

    Raises
    ------
    ConfigError
        Naming the file, table and key, for unreadable files, unknown tables or keys and
        invalid values.
    """
    p = default_config_path() if path is None else Path(path)
    raw = read_toml(p)
    defaults = raw if path is None else None
    return config_from_dict(raw, str(p), defaults=defaults)
