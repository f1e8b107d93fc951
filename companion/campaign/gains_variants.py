"""Gains variants: a gains file with named constants replaced, written back as a gains file.

Constants are named by their dotted dataclass path in :class:`companion.config.gains.GainSet`:
``paper.gamma1_s``, ``paper.kalman.snap_psd``, ``paper.estimator`` (``paper`` or ``kalman``),
``lee.k_x_N_per_m``, ``lee.kalman.measurement_sigma_m`` (the fields of
:class:`companion.control.gains.PaperGains` and :class:`companion.control.lee.LeeGains`).
A variant is built with ``dataclasses.replace``, then checked by reading its gains-file form
through the gains file reader itself (so every range a gains file has holds for it too), and
written as a YAML gains file that ``companion sim --gains FILE`` flies identically.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
from typing import Any

from companion.config.files import ConfigError, Fields, show_value
from companion.config.gains import GainSet, lee_gains_from_fields, paper_gains_from_fields


@dataclasses.dataclass(frozen=True)
class Binding:
    """A gains constant that takes a run's simulation field (``$reference_noise_m``)."""

    field: str


def plain(value: Any) -> Any:
    """JSON-ready: enums as their values, dataclasses as dicts, tuples as lists."""
    if isinstance(value, enum.Enum):
        return value.value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


def gains_values(gains: GainSet) -> dict:
    """The constants of ``gains`` (every field of paper and lee, not the source)."""
    return {"paper": plain(gains.paper), "lee": plain(gains.lee)}


def gains_digest(gains: GainSet) -> str:
    text = json.dumps(gains_values(gains), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def check_path(source: str, key: str, path: str) -> None:
    """``path`` names a constant (not a section) of GainSet.paper or GainSet.lee."""
    _leaf(source, key, GainSet(), path)


def _leaf(source: str, key: str, gains: GainSet, path: str):
    parts = path.split(".")
    if parts[0] not in ("paper", "lee") or len(parts) < 2:
        raise ConfigError(source, key, f"{path!r}: a gains constant is named paper.NAME or "
                          "lee.NAME (e.g. paper.gamma1_s, lee.kalman.snap_psd)")
    node = gains
    for depth, name in enumerate(parts):
        names = [f.name for f in dataclasses.fields(node)]
        if name not in names:
            where = ".".join(parts[:depth]) or "the gains"
            raise ConfigError(source, key, f"{path!r}: {where} has no field {name!r} (its "
                              f"fields: {', '.join(names)})")
        node = getattr(node, name)
    if dataclasses.is_dataclass(node):
        fields = ", ".join(f.name for f in dataclasses.fields(node))
        raise ConfigError(source, key, f"{path!r} is a section: name one of its fields "
                          f"({fields})")
    return node


def _converted(source: str, key: str, path: str, current, value):
    if isinstance(current, enum.Enum):
        try:
            return type(current)(value)
        except ValueError:
            options = ", ".join(m.value for m in type(current))
            raise ConfigError(source, key, f"{path}: expected one of {options}, got "
                              f"{show_value(value)}") from None
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"{path}: expected true or false, got "
                              f"{show_value(value)}")
        return value
    if isinstance(current, float | int):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(source, key, f"{path}: expected a number, got {show_value(value)}")
        return type(current)(value)
    raise ConfigError(source, key, f"{path}: cannot set a {type(current).__name__}")


def _replace(node, parts: list[str], value):
    if len(parts) == 1:
        return dataclasses.replace(node, **{parts[0]: value})
    child = getattr(node, parts[0])
    return dataclasses.replace(node, **{parts[0]: _replace(child, parts[1:], value)})


def with_overrides(source: str, key: str, gains: GainSet, overrides: dict[str, Any]) -> GainSet:
    """``gains`` with each ``path: value`` of ``overrides`` replaced (values already free of
    bindings), then checked as a gains file would be (:func:`checked`)."""
    if not overrides:
        return gains
    for path, value in overrides.items():
        current = _leaf(source, key, gains, path)
        gains = _replace(gains, path.split("."), _converted(source, key, path, current, value))
    return checked(source, key, gains)


class _Probe(Fields):
    """Fields that records every constant the gains reader reads: (section, key)."""

    def __init__(self, data, section: str, log: list):
        super().__init__("probe", data, section)
        self.log = log

    def raw(self, key, default=...):
        self.log.append((self.section, key))
        return super().raw(key, default)

    def section_of(self, key, default=None):
        value = Fields.raw(self, key, ... if default is None else default)
        return _Probe(value, self._name(key), self.log)


def _dataclass_paths(node, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(node):
        value = getattr(node, f.name)
        if dataclasses.is_dataclass(value):
            out += _dataclass_paths(value, f"{prefix}{f.name}.")
        else:
            out.append(prefix + f.name)
    return out


@functools.cache
def file_layout() -> dict[str, tuple[str, ...]]:
    """Where each gains constant sits in a gains file: ``paper.gamma1_s`` ->
    ``("paper", "reference_filters", "gamma1_s")``. Found by watching the gains file reader
    read an empty file, and matching its keys to the dataclass fields by name (the key; the
    section's name and the key, ``disturbance.bandwidth_per_s``; ``estimator.type``; the
    Kalman settings as ``estimator.NAME`` or ``kalman_NAME``), so a constant added to both
    stays covered. A constant it cannot place is an error when a variant is written."""
    log: list[tuple[str, str]] = []
    probe = _Probe({}, "", log)
    paper_gains_from_fields(probe.section_of("paper", {}))
    lee_gains_from_fields(probe.section_of("lee", {}))
    fields = {"paper": _dataclass_paths(GainSet().paper), "lee": _dataclass_paths(GainSet().lee)}
    layout: dict[str, tuple[str, ...]] = {}
    for section, key in log:
        top, *rest = section.split(".")
        candidates = [key, "_".join([*rest[-1:], key])]
        if rest and key == "type":
            candidates.append(rest[-1])
        if rest == ["estimator"]:
            candidates.append(f"kalman.{key}")
        if key.startswith("kalman_"):
            candidates.append("kalman." + key.removeprefix("kalman_"))
        for name in candidates:
            if name in fields.get(top, ()) and f"{top}.{name}" not in layout:
                layout[f"{top}.{name}"] = (top, *rest, key)
                break
    return layout


def _get(gains: GainSet, path: str):
    node = gains
    for name in path.split("."):
        node = getattr(node, name)
    return plain(node)


def gains_file_mapping(source: str, key: str, gains: GainSet) -> dict:
    """``gains`` in the layout of a gains file (companion/config/gains.py)."""
    layout = file_layout()
    missing = [f"{top}.{p}" for top in ("paper", "lee")
               for p in _dataclass_paths(getattr(gains, top)) if f"{top}.{p}" not in layout]
    if missing:
        raise ConfigError(source, key, f"{missing[0]}: the campaign cannot find where the "
                          "gains file reader reads that constant, so it cannot write the "
                          "variant (companion/campaign/gains_variants.py, file_layout)")
    data: dict[str, Any] = {"description": gains.description, "paper": {}, "lee": {}}
    for path, where in layout.items():
        node = data
        for name in where[:-1]:
            node = node.setdefault(name, {})
        node[where[-1]] = _get(gains, path)
    return data


def checked(source: str, key: str, gains: GainSet) -> GainSet:
    """``gains`` read back from its gains-file form: every range of a gains file is checked,
    and what the file would fly must be what was asked (else ConfigError)."""
    data = gains_file_mapping(source, key, gains)
    try:
        fields = Fields("as a gains file", data)
        fields.string("description", "")
        paper = paper_gains_from_fields(fields.section_of("paper", {}))
        lee = lee_gains_from_fields(fields.section_of("lee", {}))
        fields.finish()
    except ConfigError as exc:
        raise ConfigError(source, key, f"the gains variant is not valid {exc}") from None
    if plain(paper) != plain(gains.paper) or plain(lee) != plain(gains.lee):
        raise ConfigError(source, key, "the gains variant does not read back as written "
                          "(companion/campaign/gains_variants.py is behind the gains file "
                          "format)")
    return gains


def write_gains_file(path, gains: GainSet, label: str) -> None:
    """Write ``gains`` as a gains file companion sim reads back into the same constants."""
    import yaml

    data = gains_file_mapping(str(path), label, gains)
    data["description"] = f"campaign gains variant {label}"
    text = ("# written by companion campaign: " + label + "\n"
            + yaml.safe_dump(data, sort_keys=False))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def short_name(path: str) -> str:
    return path.rsplit(".", 1)[-1]


def point_label(axes: list[tuple[list[str], tuple]]) -> str:
    """``gamma1_s,gamma2_s=0.05 snap_psd=20`` for the chosen grid values."""
    words = []
    for paths, values in axes:
        names = ",".join(short_name(p) for p in paths)
        shown = [format(v, "g") if isinstance(v, float) else str(plain(v)) for v in values]
        if len(set(shown)) == 1:
            shown = shown[:1]
        words.append(f"{names}={','.join(shown)}")
    return " ".join(words)
