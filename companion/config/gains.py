"""Gains files (``configs/gains/*.yaml``): the paper controller's and the baselines' gains.

Layout::

    description: free text
    paper:
      position: {k_alpha, alpha_x, alpha_f, stiffness_s2, saturation_length_m, feedback}
      reference_filters: {gamma1_s, gamma2_s, gamma21_s, h2_m_s2, eps0}
      attitude_filter: {gamma3_s, gamma4_s}
      attitude: {k_R_N_m, k_Omega_N_m_s}
      estimator: {type: paper | kalman, snap_psd, measurement_sigma_m, ...}
      disturbance: {bandwidth_per_s, bound_m_s2}   (extension; absent or 0: off)
      thrust_law: paper | lee | kar
    lee: {k_x_N_per_m, k_v_N_s_per_m, k_R_N_m, k_Omega_N_m_s, fd_lpf_time_constant_s,
          kalman_snap_psd, kalman_measurement_sigma_m, kalman_yaw_acc_psd, kalman_yaw_sigma_rad}

Missing fields take the documented defaults (those of the dataclasses in
:mod:`companion.control.gains` and :mod:`companion.control.lee`); unknown fields are errors.
Both Kalman filters (the paper controller's extension estimator and ``lee-kf``) read into
one :class:`~companion.control.gains.KalmanSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from companion.config.files import (
    ConfigError,
    Fields,
    builtin_config_dir,
    load_yaml_mapping,
    resolve_config_path,
)
from companion.control.controller import ControllerGains
from companion.control.gains import Estimator, KalmanSettings, PaperGains
from companion.control.lee import LeeGains
from companion.control.position import PositionFeedback
from companion.control.thrust import ThrustLaw

_POSITIVE = {"minimum": 0.0, "exclusive_minimum": True}


@dataclass(frozen=True)
class GainSet(ControllerGains):
    """A gains file: the controllers' gains, with the file they came from."""

    source: str = ""
    description: str = ""


def load_gains(name_or_path: str | Path) -> GainSet:
    """A built-in gains file by name (``default``) or a YAML file path."""
    path = resolve_config_path("gains", str(name_or_path))
    data = load_yaml_mapping(path)
    fields = Fields(str(path), data)
    description = fields.string("description", "")
    paper = paper_gains_from_fields(fields.section_of("paper", {}))
    lee = lee_gains_from_fields(fields.section_of("lee", {}))
    fields.finish()
    return GainSet(paper=paper, lee=lee, source=str(path), description=description)


def default_gains_name(vehicle_name: str) -> str:
    """The gains file a vehicle flies by default: ``<vehicle>.yaml`` if shipped, else
    ``default`` (tuned for the F450)."""
    if (builtin_config_dir("gains") / f"{vehicle_name}.yaml").is_file():
        return vehicle_name
    return "default"


def _kalman_settings(f: Fields, prefix: str = "") -> KalmanSettings:
    """The Kalman fields of one section (``prefix`` names them in the ``lee:`` section)."""
    k = KalmanSettings()
    return KalmanSettings(
        snap_psd=f.number(f"{prefix}snap_psd", k.snap_psd, unit="m^2/s^7", **_POSITIVE),
        measurement_sigma_m=f.number(f"{prefix}measurement_sigma_m", k.measurement_sigma_m,
                                     unit="m", **_POSITIVE),
        yaw_acc_psd=f.number(f"{prefix}yaw_acc_psd", k.yaw_acc_psd, unit="rad^2/s^5",
                             **_POSITIVE),
        yaw_sigma_rad=f.number(f"{prefix}yaw_sigma_rad", k.yaw_sigma_rad, unit="rad",
                               **_POSITIVE),
    )


def paper_gains_from_fields(f: Fields) -> PaperGains:
    """Read the ``paper:`` section of a gains file (every field range-checked)."""
    d = PaperGains()
    pos = f.section_of("position", {})
    flt = f.section_of("reference_filters", {})
    att_f = f.section_of("attitude_filter", {})
    att = f.section_of("attitude", {})
    est = f.section_of("estimator", {})
    dist = f.section_of("disturbance", {})
    kind = Estimator(est.choice("type", [e.value for e in Estimator], d.estimator.value))
    gains = PaperGains(
        k_alpha=pos.number("k_alpha", d.k_alpha, unit="1/s", **_POSITIVE),
        alpha_x=pos.number("alpha_x", d.alpha_x, unit="1/s", **_POSITIVE),
        alpha_f=pos.number("alpha_f", d.alpha_f, unit="1/s", **_POSITIVE),
        stiffness_s2=pos.number("stiffness_s2", d.stiffness_s2, maximum=50.0, unit="1/s^2",
                                **_POSITIVE),
        saturation_length_m=pos.number("saturation_length_m", d.saturation_length_m,
                                       maximum=10.0, unit="m", **_POSITIVE),
        feedback=PositionFeedback(pos.choice("feedback", [m.value for m in PositionFeedback],
                                             d.feedback.value)),
        gamma1_s=flt.number("gamma1_s", d.gamma1_s, maximum=10.0, unit="s", **_POSITIVE),
        gamma2_s=flt.number("gamma2_s", d.gamma2_s, maximum=10.0, unit="s", **_POSITIVE),
        gamma21_s=flt.number("gamma21_s", d.gamma21_s, maximum=10.0, unit="s", **_POSITIVE),
        h2_m_s2=flt.number("h2_m_s2", d.h2_m_s2, maximum=50.0, unit="m/s^2", **_POSITIVE),
        eps0=flt.number("eps0", d.eps0, maximum=10.0, **_POSITIVE),
        gamma3_s=att_f.number("gamma3_s", d.gamma3_s, maximum=10.0, unit="s", **_POSITIVE),
        gamma4_s=att_f.number("gamma4_s", d.gamma4_s, maximum=10.0, unit="s", **_POSITIVE),
        k_R_N_m=att.number("k_R_N_m", d.k_R_N_m, unit="N m", **_POSITIVE),
        k_Omega_N_m_s=att.number("k_Omega_N_m_s", d.k_Omega_N_m_s, unit="N m s", **_POSITIVE),
        rate_yaw_gain_per_s=att.number("rate_yaw_gain_per_s", d.rate_yaw_gain_per_s,
                                       maximum=100.0, unit="1/s", **_POSITIVE),
        estimator=kind,
        kalman=_kalman_settings(est),
        thrust_law=ThrustLaw(f.choice("thrust_law", [t.value for t in ThrustLaw],
                                      d.thrust_law.value)),
        disturbance_bandwidth_per_s=dist.number(
            "bandwidth_per_s", d.disturbance_bandwidth_per_s, minimum=0.0, maximum=50.0,
            unit="1/s"),
        disturbance_bound_m_s2=dist.number("bound_m_s2", d.disturbance_bound_m_s2,
                                           maximum=20.0, unit="m/s^2", **_POSITIVE),
    )
    for section in (pos, flt, att_f, att, est, dist):
        section.finish()
    return gains


def lee_gains_from_fields(f: Fields) -> LeeGains:
    """A :class:`LeeGains` from the ``lee:`` section; missing fields take the defaults."""
    d = LeeGains()
    gains = LeeGains(
        k_x_N_per_m=f.number("k_x_N_per_m", d.k_x_N_per_m, unit="N/m", **_POSITIVE),
        k_v_N_s_per_m=f.number("k_v_N_s_per_m", d.k_v_N_s_per_m, unit="N s/m", **_POSITIVE),
        k_R_N_m=f.number("k_R_N_m", d.k_R_N_m, unit="N m", **_POSITIVE),
        k_Omega_N_m_s=f.number("k_Omega_N_m_s", d.k_Omega_N_m_s, unit="N m s", **_POSITIVE),
        fd_lpf_time_constant_s=f.number("fd_lpf_time_constant_s", d.fd_lpf_time_constant_s,
                                        unit="s", **_POSITIVE),
        rate_yaw_gain_per_s=f.number("rate_yaw_gain_per_s", d.rate_yaw_gain_per_s,
                                     maximum=100.0, unit="1/s", **_POSITIVE),
        kalman=_kalman_settings(f, prefix="kalman_"),
    )
    f.finish()
    return gains


__all__ = ["ConfigError", "GainSet", "default_gains_name", "load_gains",
           "lee_gains_from_fields", "paper_gains_from_fields"]
