"""The flights of a campaign: every draw x reference x sweep point x gains point, in that
order (run index 0, 1, ...), each with the key that identifies what it flies.

Draw ``d`` takes its values from ``numpy.random.default_rng([campaign seed, d])``: first the
run's simulation seed (used unless the file fixes or sweeps ``seed``), then each dispersion
in the file's order. Every flight of one draw flies the same dispersions (controllers,
gains, references and sweep points are compared on equal terms), and any run can be rebuilt
alone from the campaign seed and its draw index.

A run's key is a digest of everything it flies: the vehicle and reference files' contents,
the controller, every gains constant, every SimConfig field, the draw and the entry's label.
A finished run whose key is in the journal is not flown again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.campaign import gains_variants, sim_fields
from companion.campaign.spec import CampaignSpec, CaseSpec
from companion.config.files import ConfigError, resolve_config_path
from companion.config.gains import GainSet

SEED_RANGE = 2**31  # a drawn simulation seed is in [0, SEED_RANGE)


@dataclass(frozen=True)
class RunSpec:
    """One flight. ``values``: its SimConfig fields (composed, seed included); ``params``:
    the table's parameter columns (the fields the file sets, as it names them, the fields
    they compose, and the gains grid's values as ``gains.PATH``)."""

    run: int
    draw: int
    key: str
    vehicle: str
    reference: str
    case: str
    controller: str
    gains_label: str
    gains: GainSet
    gains_name: str | None  # the gains file to replay with; None: a variant (written out)
    gains_digest: str
    values: dict
    params: dict

    def sim_config(self):
        return sim_fields.sim_config(self.values, self.controller)


def _digest_of(kind: str, name: str) -> str:
    try:
        return hashlib.sha256(resolve_config_path(kind, name).read_bytes()).hexdigest()[:16]
    except OSError as exc:
        raise ConfigError(name, None, f"cannot read: {exc.strerror}") from None


def _column_value(value):
    if isinstance(value, tuple):
        return ",".join(format(v, "g") for v in value)
    return gains_variants.plain(value)


@dataclass
class _CasePoint:
    case: CaseSpec
    label: str
    static: dict[str, Any]  # overrides without bindings
    bindings: dict[str, str]  # path -> simulation field
    params: dict[str, Any]
    fixed: GainSet | None  # the variant when there are no bindings
    base: GainSet  # the entry's gains file


def _case_points(spec: CampaignSpec) -> list[_CasePoint]:
    from companion.config.gains import load_gains

    points = []
    for case in spec.controllers:
        try:
            base = load_gains(case.gains)
        except ConfigError as exc:
            raise ConfigError(spec.source, f"{case.key}.gains", str(exc)) from None
        static = {p: v for p, v in case.set.items()
                  if not isinstance(v, gains_variants.Binding)}
        bindings = {p: v.field for p, v in case.set.items()
                    if isinstance(v, gains_variants.Binding)}
        axes = [[(names, values) for values in points_] for names, points_ in case.grid]
        for combo in itertools.product(*axes) if axes else [()]:
            over = dict(static)
            params = {}
            for names, values in combo:
                for path, value in zip(names, values, strict=True):
                    over[path] = value
                    params[f"gains.{path}"] = _column_value(value)
            words = gains_variants.point_label(list(combo))
            label = f"{case.label} {words}" if words else case.label
            fixed = None
            if not bindings:
                fixed = gains_variants.with_overrides(spec.source, case.key, base, over)
            points.append(_CasePoint(case, label, over, bindings, params, fixed, base))
    return points


def _sweep_points(spec: CampaignSpec) -> list[dict[str, Any]]:
    axes = [[dict(zip(names, values, strict=True)) for values in points]
            for names, points in spec.sweep]
    return [dict(itertools.chain.from_iterable(d.items() for d in combo))
            for combo in itertools.product(*axes)] if axes else [{}]


def draw_values(spec: CampaignSpec, draw: int) -> tuple[int, dict[str, Any]]:
    """(the drawn simulation seed, the dispersions' values) of draw ``draw``."""
    rng = np.random.default_rng([spec.seed, draw])
    seed = int(rng.integers(SEED_RANGE))
    values = {}
    for name, dist in spec.dispersions:
        f = sim_fields.field_of(spec.source, name, name)
        values[name] = sim_fields.clip_to_range(f, dist.draw(rng))
    return seed, values


def _config_values(config) -> dict:
    out = {}
    for f in dataclasses.fields(config):
        if f.name in ("log_path",):
            continue
        out[f.name] = gains_variants.plain(getattr(config, f.name))
    return out


def build_plan(spec: CampaignSpec) -> list[RunSpec]:
    """Every flight of ``spec`` (ConfigError for a file it names that does not load)."""
    from companion.reference import load_trajectory
    from companion.vehicle import load_vehicle

    try:
        load_vehicle(spec.vehicle)
        vehicle_digest = _digest_of("vehicles", spec.vehicle)
    except ConfigError as exc:
        raise ConfigError(spec.source, "vehicle", str(exc)) from None
    ref_digests = {}
    for ref in spec.references:
        try:
            load_trajectory(ref)
            ref_digests[ref] = _digest_of("trajectories", ref)
        except ConfigError as exc:
            raise ConfigError(spec.source, "references", str(exc)) from None
    cases = _case_points(spec)
    sweeps = _sweep_points(spec)
    order = [*spec.sim, *(n for names, _ in spec.sweep for n in names),
             *(n for n, _ in spec.dispersions)]
    variants: dict[tuple, GainSet] = {}
    plan = []
    for draw in range(spec.runs):
        drawn_seed, drawn = draw_values(spec, draw)
        for ref in spec.references:
            for point in sweeps:
                named = {**spec.sim, **point, **drawn}
                named = {k: named[k] for k in order}
                values = sim_fields.compose(named)
                values.setdefault("seed", drawn_seed)
                params = {k: _column_value(v) for k, v in named.items()}
                for target in ("wind", "initial_position_offset_m", "sensor_noise"):
                    if target in values and target not in named:
                        params[target] = _column_value(values[target])
                params.setdefault("seed", values["seed"])
                for cp in cases:
                    run_config = sim_fields.sim_config(values, cp.case.controller)
                    gains, extra = _gains_of(spec, cp, named, run_config, variants)
                    key_data = {"vehicle": vehicle_digest, "reference": ref,
                                "reference_file": ref_digests[ref], "case": cp.label,
                                "gains": gains_variants.gains_values(gains),
                                "config": _config_values(run_config), "draw": draw}
                    key = hashlib.sha256(json.dumps(key_data, sort_keys=True).encode()
                                         ).hexdigest()[:20]
                    plain_file = not cp.case.set and not cp.case.grid
                    plan.append(RunSpec(
                        run=len(plan), draw=draw, key=key, vehicle=spec.vehicle,
                        reference=ref, case=cp.case.label, controller=cp.case.controller,
                        gains_label=cp.label, gains=gains,
                        gains_name=cp.case.gains if plain_file else None,
                        gains_digest=gains_variants.gains_digest(gains),
                        values=values, params={**params, **cp.params, **extra}))
    return plan


def _gains_of(spec, cp: _CasePoint, named: dict, config, variants: dict):
    """The gains of case point ``cp`` for a run whose fields are ``named`` (composed into
    ``config``): its bindings take the run's values."""
    if not cp.bindings:
        return cp.fixed, {}
    over = dict(cp.static)
    extra = {}
    for path, field in cp.bindings.items():
        if field in named:
            value = named[field]
        elif field in sim_fields.COMPOSED:
            value = 0.0  # a composed part not set is 0
        else:
            value = getattr(config, field)
        over[path] = value
        extra[f"gains.{path}"] = _column_value(value)
    memo = (cp.label, json.dumps(gains_variants.plain(over), sort_keys=True))
    if memo not in variants:
        where = f"{cp.case.key} ({cp.label}, with " + ", ".join(
            f"{p} = {v}" for p, v in over.items() if p in cp.bindings) + ")"
        variants[memo] = gains_variants.with_overrides(spec.source, where, cp.base, over)
    return variants[memo], extra


def variant_file_name(case: str, digest: str) -> str:
    """``<entry label>-<digest of its constants>.yaml`` (the grid point's label is inside)."""
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", case).strip("-.")[:40] or "gains"
    return f"{slug}-{digest}.yaml"


def plan_summary(spec: CampaignSpec, plan: list[RunSpec]) -> dict:
    """Counts for the start-up line and --dry-run."""
    return {"flights": len(plan), "draws": spec.runs, "references": len(spec.references),
            "sweep_points": len(_sweep_points(spec)),
            "gains_points": len({(r.case, r.gains_label) for r in plan}),
            "controllers": len(spec.controllers)}
