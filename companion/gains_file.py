"""Gains files (``configs/gains/*.yaml``): the paper controller's and the baselines' gains.

Layout::

    description: free text
    paper:                       # companion.control.gains.paper_gains_from_fields
      position: {k_alpha, alpha_x, alpha_f, stiffness_s2, feedback}
      reference_filters: {gamma1_s, gamma2_s, gamma21_s, h2_m_s2, eps0}
      attitude_filter: {gamma3_s, gamma4_s}
      attitude: {k_R_N_m, k_Omega_N_m_s}
      estimator: {type: paper | kalman, snap_psd, measurement_sigma_m, ...}
      thrust_law: paper | lee | kar
    lee: {k_x_N_per_m, k_v_N_s_per_m, k_R_N_m, k_Omega_N_m_s, fd_lpf_time_constant_s, ...}

Missing fields take the documented defaults; unknown fields are errors.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .config_io import (
    ConfigError,
    Fields,
    builtin_config_dir,
    load_yaml_mapping,
    resolve_config_path,
)
from .control.gains import PaperGains, paper_gains_from_fields
from .control.lee import LeeGains, lee_gains_from_fields


@dataclass(frozen=True)
class GainSet:
    source: str
    description: str
    paper: PaperGains
    lee: LeeGains


def load_gains(name_or_path: str | Path) -> GainSet:
    """A built-in gains file by name (``default``) or a YAML file path."""
    path = resolve_config_path("gains", str(name_or_path))
    data = load_yaml_mapping(path)
    fields = Fields(str(path), data)
    description = fields.string("description", "")
    paper = paper_gains_from_fields(fields.section_of("paper", {}))
    lee = lee_gains_from_fields(fields.section_of("lee", {}))
    fields.finish()
    return GainSet(str(path), description, paper, lee)


def default_gains_name(vehicle_name: str) -> str:
    """The gains file a vehicle flies by default: ``<vehicle>.yaml`` if shipped, else
    ``default`` (tuned for the F450)."""
    if (builtin_config_dir("gains") / f"{vehicle_name}.yaml").is_file():
        return vehicle_name
    return "default"


__all__ = ["ConfigError", "GainSet", "default_gains_name", "load_gains"]
