"""Logged poses of a target: the common form every log reader produces.

A :class:`PoseLog` holds samples of position (local NED, m) and heading (rad) with their own
timestamps (s), in file order, plus where each sample came from (file and row or message
index) so every error can point into the file. ``check_pose_log`` finds what must not be
flown: time that does not increase, duplicated stamps, NaN rows, gaps over a limit, units that
look wrong. Pure: readers live elsewhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


class ReferenceLogError(ValueError):
    """A pose log cannot be used; the message names the file and where in it."""


@dataclass
class PoseLog:
    source: str  # file path (and topic / message) for messages
    times_s: np.ndarray  # (N,) sample times, s
    pos_ned_m: np.ndarray  # (N, 3) local NED, m
    yaw_rad: np.ndarray  # (N,) heading, rad (NaN where the log had none)
    where: list[str] = field(default_factory=list)  # per sample: "line 12", "message 340"

    def __post_init__(self) -> None:
        n = len(self.times_s)
        if self.pos_ned_m.shape != (n, 3) or self.yaw_rad.shape != (n,):
            raise ReferenceLogError(f"{self.source}: inconsistent sample arrays")
        if not self.where:
            self.where = [f"sample {i}" for i in range(n)]

    def __len__(self) -> int:
        return len(self.times_s)

    def slice(self, mask: np.ndarray) -> PoseLog:
        idx = np.flatnonzero(mask)
        return PoseLog(self.source, self.times_s[idx], self.pos_ned_m[idx], self.yaw_rad[idx],
                       [self.where[i] for i in idx])


@dataclass
class LogCheck:
    warnings: list[str] = field(default_factory=list)
    dropped: int = 0


def check_pose_log(log: PoseLog, max_gap_s: float = 1.0, drop_bad_rows: bool = True
                   ) -> tuple[PoseLog, LogCheck]:
    """Validate ``log``; returns the usable log and what was found.

    Errors (ReferenceLogError): fewer than 2 samples; time going backwards; a gap over
    ``max_gap_s``. Rows with NaN position (or duplicated stamps) are dropped with a warning
    naming them when ``drop_bad_rows``, refused otherwise. A missing heading (NaN yaw) is
    filled from the previous one with a warning. Values that look like the wrong unit
    (positions over 10 km, a heading beyond 100 rad) are errors.
    """
    check = LogCheck()
    src = log.source
    if len(log) < 2:
        raise ReferenceLogError(f"{src}: {len(log)} usable sample(s); need at least 2")
    bad = ~np.isfinite(log.pos_ned_m).all(axis=1) | ~np.isfinite(log.times_s)
    if bad.any():
        rows = ", ".join(log.where[i] for i in np.flatnonzero(bad)[:5])
        more = f" and {int(bad.sum()) - 5} more" if bad.sum() > 5 else ""
        if not drop_bad_rows:
            raise ReferenceLogError(f"{src}: non-finite time or position at {rows}{more}")
        check.warnings.append(f"{src}: dropped {int(bad.sum())} row(s) with non-finite time or "
                              f"position ({rows}{more})")
        check.dropped += int(bad.sum())
        log = log.slice(~bad)
    dt = np.diff(log.times_s)
    back = np.flatnonzero(dt < 0)
    if back.size:
        i = back[0] + 1
        raise ReferenceLogError(
            f"{src}: time goes back at {log.where[i]} ({log.times_s[i - 1]:.6f} s then "
            f"{log.times_s[i]:.6f} s); the log must be in time order")
    dup = np.flatnonzero(dt == 0)
    if dup.size:
        keep = np.ones(len(log), bool)
        keep[dup + 1] = False
        check.warnings.append(f"{src}: dropped {dup.size} sample(s) with a duplicated time "
                              f"stamp (first at {log.where[dup[0] + 1]})")
        check.dropped += int(dup.size)
        log = log.slice(keep)
        dt = np.diff(log.times_s)
    if len(log) < 2:
        raise ReferenceLogError(f"{src}: fewer than 2 samples left after dropping bad rows")
    gaps = np.flatnonzero(dt > max_gap_s)
    if gaps.size:
        i = gaps[0] + 1
        raise ReferenceLogError(
            f"{src}: a gap of {dt[gaps[0]]:.3f} s before {log.where[i]} (limit "
            f"{max_gap_s:g} s); cut the log with a time window or raise the gap limit")
    big = np.abs(log.pos_ned_m).max()
    if big > 1e4:
        raise ReferenceLogError(f"{src}: positions reach {big:.3g} m: the units look wrong "
                                "(expected metres, local NED)")
    yaw = log.yaw_rad.copy()
    if not np.isfinite(yaw).all():
        missing = int((~np.isfinite(yaw)).sum())
        last = 0.0
        for i in range(len(yaw)):
            if math.isfinite(yaw[i]):
                last = yaw[i]
            else:
                yaw[i] = last
        check.warnings.append(f"{src}: {missing} sample(s) without a heading: the previous "
                              "heading is held")
        log = PoseLog(log.source, log.times_s, log.pos_ned_m, yaw, log.where)
    if np.abs(yaw).max() > 100.0:
        raise ReferenceLogError(f"{src}: headings reach {np.abs(yaw).max():.3g}: the units "
                                "look wrong (expected radians)")
    return log, check
