"""The distributions a campaign's ``dispersions:`` draw from, read from the campaign file.

Forms (one key each)::

    {uniform: [LO, HI]}                        # LO <= x <= HI
    {normal: {mean: M, std: S, clip: [LO, HI]}}   # clip optional; also {normal: [M, S]}
    {choice: [V1, V2, ...]}                    # one of the values, each equally likely
    {choice: [V1, V2], weights: [W1, W2]}      # ... with these relative weights

Each distribution draws one value from a ``numpy.random.Generator``. Whether its values fit
the field they disperse is checked by :mod:`.sim_fields` (``support``: the interval every
draw lies in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from companion.config.files import ConfigError, show_value

FORMS = ("uniform", "normal", "choice")
# a normal without clip may reach outside its field's range at most this often (else the file
# must clip it); the rare draw beyond is clipped to the range (docs/campaigns.md)
NORMAL_TAIL_ALLOWED = 1e-6


@dataclass(frozen=True)
class Uniform:
    low: float
    high: float

    def draw(self, rng) -> float:
        return float(rng.uniform(self.low, self.high)) if self.high > self.low else self.low

    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def describe(self) -> str:
        return f"uniform [{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Normal:
    mean: float
    std: float
    clip: tuple[float, float] | None = None

    def draw(self, rng) -> float:
        value = float(rng.normal(self.mean, self.std))
        if self.clip is not None:
            value = min(max(value, self.clip[0]), self.clip[1])
        return value

    def support(self) -> tuple[float, float]:
        return self.clip if self.clip is not None else (-math.inf, math.inf)

    def tail_beyond(self, low: float, high: float) -> float:
        """The probability of a draw outside [low, high] (before any clip)."""
        if self.std == 0.0:
            return 0.0 if low <= self.mean <= high else 1.0
        z = 1.0 / (self.std * math.sqrt(2.0))
        below = 0.5 * math.erfc((self.mean - low) * z) if math.isfinite(low) else 0.0
        above = 0.5 * math.erfc((high - self.mean) * z) if math.isfinite(high) else 0.0
        return below + above

    def describe(self) -> str:
        clip = f", clip [{self.clip[0]:g}, {self.clip[1]:g}]" if self.clip else ""
        return f"normal (mean {self.mean:g}, std {self.std:g}{clip})"


@dataclass(frozen=True)
class Choice:
    values: tuple[Any, ...]
    weights: tuple[float, ...] | None = None

    def draw(self, rng):
        if self.weights is None:
            index = int(rng.integers(len(self.values)))
        else:
            total = sum(self.weights)
            index = int(rng.choice(len(self.values), p=[w / total for w in self.weights]))
        return self.values[index]

    def support(self) -> tuple[float, float] | None:
        numbers = [v for v in self.values if _is_number(v)]
        return (min(numbers), max(numbers)) if len(numbers) == len(self.values) else None

    def describe(self) -> str:
        return f"choice of {len(self.values)} values"


Distribution = Uniform | Normal | Choice


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(source: str, key: str, value, what: str) -> float:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise ConfigError(source, key, f"{what}: expected a finite number, got "
                          f"{show_value(value)}")
    return float(value)


def _pair(source: str, key: str, value, what: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(source, key, f"{what}: expected [LO, HI], got {show_value(value)}")
    low, high = (_number(source, key, v, what) for v in value)
    if low > high:
        raise ConfigError(source, key, f"{what}: LO {low:g} is above HI {high:g}")
    return low, high


def parse_distribution(source: str, key: str, value) -> Distribution:
    """The distribution a ``dispersions:`` entry names (module docstring). ``source`` and
    ``key`` name the file and the field in every error."""
    forms = ", ".join(f"{{{f}: ...}}" for f in FORMS)
    if not isinstance(value, dict):
        raise ConfigError(source, key, f"expected a distribution ({forms}), got "
                          f"{show_value(value)}; a fixed value goes under sim:, a list of "
                          "values to fly each of under sweep:")
    form = [k for k in value if k in FORMS]
    extra = sorted(str(k) for k in value if k not in FORMS and k != "weights")
    if len(form) != 1 or extra or ("weights" in value and form != ["choice"]):
        bad = extra[0] if extra else ("weights" if form != ["choice"] and "weights" in value
                                      else None)
        raise ConfigError(source, f"{key}.{bad}" if bad else key,
                          f"expected exactly one of {forms} (and weights only with choice), "
                          f"got keys {show_value(sorted(map(str, value)))}")
    form = form[0]
    body = value[form]
    if form == "uniform":
        low, high = _pair(source, key, body, "uniform")
        return Uniform(low, high)
    if form == "normal":
        return _normal(source, key, body)
    if not isinstance(body, list) or not body:
        raise ConfigError(source, key, f"choice: expected a non-empty list of values, got "
                          f"{show_value(body)}")
    weights = None
    if "weights" in value:
        raw = value["weights"]
        if not isinstance(raw, list) or len(raw) != len(body):
            raise ConfigError(source, f"{key}.weights", f"expected {len(body)} weights, one per "
                              f"value, got {show_value(raw)}")
        weights = tuple(_number(source, f"{key}.weights", w, "weight") for w in raw)
        if any(w < 0 for w in weights) or not sum(weights) > 0:
            raise ConfigError(source, f"{key}.weights", "weights must be >= 0 and not all 0")
    return Choice(tuple(body), weights)


def _normal(source: str, key: str, body) -> Normal:
    if isinstance(body, list):
        if len(body) != 2:
            raise ConfigError(source, key, f"normal: expected [MEAN, STD] or {{mean, std, "
                              f"clip}}, got {show_value(body)}")
        body = {"mean": body[0], "std": body[1]}
    if not isinstance(body, dict):
        raise ConfigError(source, key, f"normal: expected {{mean: M, std: S, clip: [LO, HI]}}, "
                          f"got {show_value(body)}")
    unknown = sorted(str(k) for k in body if k not in ("mean", "std", "clip"))
    if unknown:
        raise ConfigError(source, f"{key}.{unknown[0]}", "unknown field (known fields here: "
                          "mean, std, clip)")
    for needed in ("mean", "std"):
        if needed not in body:
            raise ConfigError(source, f"{key}.{needed}", "missing (required)")
    mean = _number(source, f"{key}.mean", body["mean"], "normal mean")
    std = _number(source, f"{key}.std", body["std"], "normal std")
    if std < 0:
        raise ConfigError(source, f"{key}.std", f"expected >= 0, got {std:g}")
    clip = _pair(source, f"{key}.clip", body["clip"], "clip") if "clip" in body else None
    return Normal(mean, std, clip)
