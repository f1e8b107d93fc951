"""The per-step control log (docs/design.md, "Flight records").

One CSV row per control step: time, vehicle state, the reference sample the controller saw,
the true reference where known, the controller's estimates, the commands and the errors,
and the hover-thrust estimate (``hover_thrust_est``, normalized: the collective that hovers,
companion/vehicle/hover_thrust.py; empty (NaN) where there is none: ``companion sim``,
actuator output).
CSV with a header opens in pandas (``pandas.read_csv``) and PlotJuggler. Rows are flushed
at least once a second of log time, so a crash or Ctrl-C loses at most the last second.

Given the vehicle that flew, the writer also leaves a sidecar ``<stem>.meta.json`` next to the
CSV (the CSV itself stays plain): the vehicle's name and file and its limits
(:func:`vehicle_limits`), which ``companion plot`` draws without being told the vehicle.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import secrets
from collections.abc import Callable
from pathlib import Path

from companion.control import so3
from companion.control.types import Command, Diagnostics, ReferenceSample, VehicleState
from companion.records.files import LOG_FILE_MODE, LogFile, LogWriter
from companion.vehicle import VehicleModel, actuator_scales

COLUMNS = (
    "t_s",
    "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "qw", "qx", "qy", "qz", "p_rad_s", "q_rad_s", "r_rad_s",
    "ref_t_s", "ref_x_m", "ref_y_m", "ref_z_m", "ref_yaw_rad", "ref_new",
    "true_x_m", "true_y_m", "true_z_m", "true_vx_m_s", "true_vy_m_s", "true_vz_m_s",
    "true_ax_m_s2", "true_ay_m_s2", "true_az_m_s2",
    "est_vx_m_s", "est_vy_m_s", "est_vz_m_s", "est_ax_m_s2", "est_ay_m_s2", "est_az_m_s2",
    "thrust_cmd_N", "mx_cmd_Nm", "my_cmd_Nm", "mz_cmd_Nm",
    "fdx_N", "fdy_N", "fdz_N",
    "qd_w", "qd_x", "qd_y", "qd_z", "pd_rad_s", "qd_rad_s", "rd_rad_s",
    "pos_err_m", "att_err_deg",
    "hover_thrust_est",
)

_NAN3 = (math.nan, math.nan, math.nan)

META_SUFFIX = ".meta.json"
META_FORMAT = "companion-control-log-meta/1"


def meta_path(log_path: str | Path) -> Path:
    """The sidecar of the control log at ``log_path``: ``<stem>.meta.json`` beside it."""
    path = Path(log_path)
    return path.with_name(path.stem + META_SUFFIX)


def vehicle_limits(vehicle: VehicleModel) -> dict:
    """A vehicle's thrust and moment limits, as ``companion plot`` draws them:
    ``max_thrust_N``, the rotors' summed maximum thrust (N), and ``max_moment_Nm``, the
    mixer's full-scale (roll, pitch, yaw) moments (N m: 1 / k_rp, 1 / k_rp, 1 / k_y of
    :func:`companion.vehicle.actuator_scales`); ``vehicle`` names it."""
    scales = actuator_scales(vehicle)
    roll_pitch = 1.0 / scales.roll_pitch_scale_per_Nm
    return {"vehicle": vehicle.name, "max_thrust_N": vehicle.max_total_thrust_N,
            "max_moment_Nm": (roll_pitch, roll_pitch, 1.0 / scales.yaw_scale_per_Nm)}


def vehicle_meta(vehicle: VehicleModel, log_name: str | None = None) -> dict:
    """The sidecar's content for a flight of ``vehicle`` (JSON-ready)."""
    scales = actuator_scales(vehicle)
    limits = vehicle_limits(vehicle)
    roll_pitch, _, yaw = limits["max_moment_Nm"]
    return {
        "format": META_FORMAT,
        "log": log_name,
        "vehicle": vehicle.name,
        "vehicle_source": vehicle.source,
        "max_thrust_N": limits["max_thrust_N"],  # sum of the rotors' max thrusts
        "max_collective_thrust_N": scales.max_collective_thrust_N,  # F_max: u_t = 1
        "max_roll_pitch_moment_Nm": roll_pitch,  # 1 / roll_pitch_scale_per_Nm
        "max_yaw_moment_Nm": yaw,  # 1 / yaw_scale_per_Nm
    }


def read_meta(log_path: str | Path) -> dict | None:
    """The sidecar of the control log at ``log_path``, or None when it has none. Raises
    ValueError naming the sidecar when it is not a JSON object."""
    path = meta_path(log_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the control log's sidecar: {exc}") from None
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"{path}: not JSON ({exc}); delete it or give the vehicle") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    return meta


def limits_from_meta(meta: dict, source: str | Path = "sidecar") -> dict | None:
    """The limits (as :func:`vehicle_limits`) a sidecar records, or None when it records
    none. Raises ValueError naming ``source`` for a sidecar with only some of them."""
    keys = ("max_thrust_N", "max_roll_pitch_moment_Nm", "max_yaw_moment_Nm")
    present = [k for k in keys if meta.get(k) is not None]
    if not present:
        return None
    if len(present) != len(keys):
        missing = ", ".join(k for k in keys if k not in present)
        raise ValueError(f"{source}: incomplete vehicle limits (missing {missing})")
    roll_pitch, yaw = meta["max_roll_pitch_moment_Nm"], meta["max_yaw_moment_Nm"]
    limits = {"max_thrust_N": meta["max_thrust_N"],
              "max_moment_Nm": (roll_pitch, roll_pitch, yaw)}
    if isinstance(meta.get("vehicle"), str):
        limits["vehicle"] = meta["vehicle"]
    return limits


def _write_meta(log_path: Path, vehicle: VehicleModel | None) -> None:
    """Write (atomically) the sidecar of a new log; with no vehicle remove a stale one, so a
    log never carries the limits of an earlier flight written to the same name. The text goes
    to a new temporary file of a unique name (created exclusively, never through a symlink),
    then replaces the sidecar's name (a symlink there is replaced, not followed)."""
    path = meta_path(log_path)
    if vehicle is None:
        path.unlink(missing_ok=True)
        return
    data = (json.dumps(vehicle_meta(vehicle, log_path.name), indent=2, allow_nan=False)
            + "\n").encode("utf-8")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, flags, LOG_FILE_MODE)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class ControlLogWriter(LogWriter):
    """Writes control-log rows to ``path`` as the flight goes; with ``vehicle`` (the vehicle
    that flies) also the sidecar ``<stem>.meta.json`` (:func:`vehicle_meta`), when it opens.

    A failed write (a full disk) or a row that would take the file beyond ``max_bytes``
    (None: no cap; the header counts) stops the log: :attr:`error` says why ("control log
    ... reached its 500 MB cap at t = 1834.2 s: logging stopped"), ``on_error(message)`` is
    called once; :meth:`write` and :meth:`close` never raise. Opening raises OSError (a
    symlink at ``path`` is refused, never followed)."""

    def __init__(self, path: str | Path, flush_interval_s: float = 1.0,
                 vehicle: VehicleModel | None = None, max_bytes: int | None = None,
                 on_error: Callable[[str], None] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.vehicle = vehicle
        self.meta_path = meta_path(self.path) if vehicle is not None else None
        _write_meta(self.path, vehicle)
        self._out = LogFile(self.path, "control log", max_bytes, on_error)
        self._line = io.StringIO()
        self._writer = csv.writer(self._line)
        self._flush_interval_s = flush_interval_s
        self._last_flush_t = -math.inf
        self.rows = 0  # rows in the file (written or pending)
        self._put(COLUMNS, "at the header")
        self._out.flush("at the header")

    def _put(self, row, when: str) -> bool:
        line = self._line
        line.seek(0)
        line.truncate()
        self._writer.writerow(row)
        return self._out.put(line.getvalue().encode("utf-8"), when)

    def write(self, state: VehicleState, ref: ReferenceSample, cmd: Command,
              diagnostics: Diagnostics | None, truth=None, pos_err_m: float = math.nan,
              att_err_deg: float = math.nan, hover_thrust_est: float = math.nan) -> None:
        if self._out.error is not None:
            return
        q = so3.rotation_to_quaternion(state.R_body_to_ned)
        qd = so3.rotation_to_quaternion(cmd.R_d)
        if truth is not None:
            true = (*truth.pos_ned_m, *truth.vel_ned_m_s, *truth.acc_ned_m_s2)
        else:
            true = _NAN3 * 3
        if diagnostics is not None:
            est_v, est_a = diagnostics.v_d_est_m_s, diagnostics.a_d_est_m_s2
        else:
            est_v = est_a = _NAN3
        when = f"at t = {state.t_s:.1f} s"
        if self._put((
            state.t_s, *state.pos_ned_m, *state.vel_ned_m_s, *q, *state.omega_frd_rad_s,
            ref.t_s, *ref.pos_ned_m, ref.yaw_rad, int(ref.is_new),
            *true, *est_v, *est_a,
            cmd.thrust_N, *cmd.moment_frd_Nm, *cmd.thrust_vector_ned_N, *qd,
            *cmd.omega_d_frd_rad_s, pos_err_m, att_err_deg, hover_thrust_est,
        ), when):
            self.rows += 1
        if state.t_s - self._last_flush_t >= self._flush_interval_s:
            self._out.flush(when)
            self._last_flush_t = state.t_s

    def close(self) -> None:
        self._out.close()

    def __enter__(self) -> ControlLogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
