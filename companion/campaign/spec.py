"""Reading a campaign file (docs/campaigns.md has the format): every key checked, unknown
keys refused, each error naming the file and the key.

Top level::

    name, description, vehicle, seed, runs, references, sim, sweep, dispersions,
    controllers, report

``sim:`` fixes simulation fields, ``sweep:`` flies every combination of listed values,
``dispersions:`` draws each field from a distribution, once per draw (``runs:`` draws).
A key naming several fields (``"paper.gamma1_s, paper.gamma2_s"``) moves them together: each
listed value is one value for all, or a list of one value each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.campaign import gains_variants, sim_fields
from companion.campaign.distributions import Choice, Distribution, parse_distribution
from companion.config.files import ConfigError, Fields, load_yaml_mapping, show_value

TOP_KEYS = ("name", "description", "vehicle", "seed", "runs", "references", "sim", "sweep",
            "dispersions", "controllers", "report")
CASE_KEYS = ("label", "controller", "gains", "set", "grid")
MAX_RUNS = 1_000_000
MAX_AXIS_VALUES = 10_000

Axis = tuple[list[str], list[tuple]]  # field names moving together, and their value tuples


@dataclass(frozen=True)
class CaseSpec:
    """One ``controllers:`` entry: a controller, its gains file, fixed gains constants
    (``set``, values or :class:`~.gains_variants.Binding`) and a grid over constants."""

    label: str
    controller: str
    gains: str
    key: str  # where it is in the file: controllers[i]
    set: dict[str, Any] = field(default_factory=dict)
    grid: list[Axis] = field(default_factory=list)


@dataclass(frozen=True)
class CampaignSpec:
    path: Path
    name: str
    description: str
    vehicle: str
    seed: int
    runs: int
    references: list[str]
    sim: dict[str, Any]
    sweep: list[Axis]
    dispersions: list[tuple[str, Distribution]]
    controllers: list[CaseSpec]
    report: list = field(default_factory=list)

    @property
    def source(self) -> str:
        return str(self.path)


def _near(base: Path, value: str) -> str:
    """A file named in the campaign file: relative to the campaign file's folder when it is
    there (as an absolute path), else as written (a built-in name, or relative to the current
    folder)."""
    candidate = Path(value)
    if candidate.suffix in (".yaml", ".yml") and not candidate.is_absolute():
        beside = base / candidate
        if beside.is_file():
            return str(beside.resolve())
    return value


def _names(source: str, at: str, key) -> list[str]:
    names = [part.strip() for part in str(key).split(",")]
    if not all(names):
        raise ConfigError(source, at, "expected field names separated by commas")
    if len(set(names)) != len(names):
        raise ConfigError(source, at, "a field is named twice")
    return names


def _axis(source: str, where: str, key, values, check) -> Axis:
    """One sweep or grid axis: ``key`` names one field or several moving together."""
    at = f"{where}.{key}"
    names = _names(source, at, key)
    if not isinstance(values, list) or not values:
        raise ConfigError(source, at, f"expected a non-empty list of values to fly each of, got "
                          f"{show_value(values)}")
    if len(values) > MAX_AXIS_VALUES:
        raise ConfigError(source, at, f"{len(values)} values: at most {MAX_AXIS_VALUES}")
    points = []
    for item in values:
        if len(names) == 1:
            point = (item,)
        elif isinstance(item, list):
            if len(item) != len(names):
                raise ConfigError(source, at, f"{show_value(item)}: expected {len(names)} "
                                  f"values (one for each of {', '.join(names)}) or one for all")
            point = tuple(item)
        else:
            point = (item,) * len(names)
        points.append(tuple(check(at, name, v) for name, v in zip(names, point, strict=True)))
    return names, points


def _sim_check(source: str):
    def check(at: str, name: str, value):
        return sim_fields.check_value(source, at, sim_fields.field_of(source, at, name), value)
    return check


def _gains_check(source: str):
    def check(at: str, path: str, value):
        gains_variants.check_path(source, at, path)
        if isinstance(value, str) and value.startswith("$"):
            raise ConfigError(source, at, "a $field binding goes under set:, not grid:")
        return value
    return check


def _mapping(source: str, key: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(source, key, f"expected a mapping of field: value, got "
                          f"{show_value(value)}")
    return value


def _case(source: str, base: Path, index: int, item) -> CaseSpec:
    from companion.control.controller import ControllerKind

    where = f"controllers[{index}]"
    if isinstance(item, str):  # "- lee-kf": that controller with the default gains
        item = {"controller": item}
    f = Fields(source, _mapping(source, where, item), where)
    kinds = [k.value for k in ControllerKind]
    controller = f.choice("controller", kinds)
    gains = _near(base, f.string("gains", "default"))
    stem = Path(gains).stem
    label = f.string("label", controller if stem == "default" else f"{controller} {stem}")
    overrides: dict[str, Any] = {}
    for path, value in _mapping(source, f"{where}.set", f.raw("set", {})).items():
        at = f"{where}.set.{path}"
        gains_variants.check_path(source, at, str(path))
        if isinstance(value, str) and value.startswith("$"):
            sim_fields.field_of(source, at, value[1:])
            value = gains_variants.Binding(value[1:])
        overrides[str(path)] = value
    grid = [_axis(source, f"{where}.grid", key, values, _gains_check(source))
            for key, values in _mapping(source, f"{where}.grid", f.raw("grid", {})).items()]
    paths = [p for names, _ in grid for p in names] + list(overrides)
    if len(set(paths)) != len(paths):
        twice = sorted({p for p in paths if paths.count(p) > 1})[0]
        raise ConfigError(source, f"{where}.{twice}", "set twice (under set: or grid:)")
    f.finish()
    return CaseSpec(label, controller, gains, where, overrides, grid)


def read_campaign(path: str | Path, overrides: dict[str, Any] | None = None) -> CampaignSpec:
    """The campaign in ``path``; ``overrides`` (``--set KEY=VALUE``) replace top-level
    ``runs``/``seed`` or ``sim:`` fields before the checks. Raises ConfigError."""
    path = Path(path)
    data = load_yaml_mapping(path)
    source = str(path)
    for key, value in (overrides or {}).items():
        if key in ("runs", "seed"):
            data[key] = value
        else:
            data["sim"] = {**_mapping(source, "sim", data.get("sim")), key: value}
    f = Fields(source, data)
    base = path.resolve().parent
    name = f.string("name", path.stem)
    if not name or any(c in name for c in "/\\") or name.startswith("."):
        raise f.error("name", f"expected a plain name (a folder name), got {show_value(name)}")
    description = f.string("description", "")
    vehicle = _near(base, f.string("vehicle", "f450"))
    seed = f.integer("seed", 0, minimum=0, maximum=2**32 - 1)
    refs = f.raw("references", ["figure8"])
    if isinstance(refs, str):
        refs = [refs]
    if not isinstance(refs, list) or not refs or not all(isinstance(r, str) for r in refs):
        raise f.error("references", f"expected a list of trajectory names or files, got "
                      f"{show_value(refs)}")
    if len(set(refs)) != len(refs):
        raise f.error("references", "a reference is listed twice")
    references = [_near(base, r) for r in refs]
    check = _sim_check(source)
    sim = {str(k): check(f"sim.{k}", str(k), v)
           for k, v in _mapping(source, "sim", f.raw("sim", {})).items()}
    sweep = [_axis(source, "sweep", k, v, check)
             for k, v in _mapping(source, "sweep", f.raw("sweep", {})).items()]
    dispersions = []
    for key, value in _mapping(source, "dispersions", f.raw("dispersions", {})).items():
        at = f"dispersions.{key}"
        target = sim_fields.field_of(source, at, str(key))
        dist = parse_distribution(source, at, value)
        sim_fields.check_distribution(source, at, target, dist)
        if isinstance(dist, Choice):  # its values as the field takes them (floats, tuples)
            dist = Choice(tuple(sim_fields.check_value(source, at, target, v)
                                for v in dist.values), dist.weights)
        dispersions.append((str(key), dist))
    sim_fields.check_conflicts(source, [*sim, *(n for names, _ in sweep for n in names),
                                        *(n for n, _ in dispersions)])
    if f.has("runs"):
        runs = f.integer("runs", minimum=1, maximum=MAX_RUNS)
    elif dispersions:
        raise f.error("runs", "missing: with dispersions, say how many draws to fly (runs: N)")
    else:
        runs = 1
    raw_cases = f.raw("controllers", ["paper"])
    if not isinstance(raw_cases, list) or not raw_cases:
        raise f.error("controllers", f"expected a list of controller entries, got "
                      f"{show_value(raw_cases)}")
    cases = [_case(source, base, i, item) for i, item in enumerate(raw_cases)]
    labels = [c.label for c in cases]
    if len(set(labels)) != len(labels):
        twice = sorted({x for x in labels if labels.count(x) > 1})[0]
        raise f.error("controllers", f"label {twice!r} is used twice: give each entry its own "
                      "label")
    from companion.campaign.report import parse_reports

    report = parse_reports(source, f.raw("report", []))
    f.finish()
    return CampaignSpec(path, name, description, vehicle, seed, runs, references, sim, sweep,
                        dispersions, cases, report)


def parse_set_option(text: str) -> tuple[str, Any]:
    """``--set KEY=VALUE``: the value read as YAML (``4``, ``0.5``, ``[1, 2]``, ``null``)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--set {text!r}: expected KEY=VALUE, e.g. duration_s=4 or runs=3")
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError:
        raise ValueError(f"--set {text!r}: the value is not a YAML value") from None
    return key.strip(), parsed
