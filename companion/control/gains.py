"""Gains of the paper's controller, as validated frozen dataclasses (no file I/O here)."""

from __future__ import annotations

from dataclasses import dataclass

from ..config_io import Fields
from .position import PositionFeedback
from .thrust import ThrustLaw


@dataclass(frozen=True)
class KalmanEstimatorGains:
    """Constant-jerk Kalman filter on the reference samples (extension estimator)."""

    snap_psd: float = 50.0  # white snap power spectral density, m^2/s^7
    measurement_sigma_m: float = 0.002
    yaw_acc_psd: float = 1.0  # PSD of the yaw jerk, rad^2/s^5
    yaw_sigma_rad: float = 0.01


@dataclass(frozen=True)
class PaperGains:
    """Everything the paper's controller needs besides the vehicle's mass and inertia.

    Units: k_alpha, alpha_x, alpha_f in 1/s (as used in eqs. pos2-pos5 with tanh of metres);
    stiffness in 1/s^2 (the paper fixes 2); gammas in s; h2 in m/s^2; k_R in N m; k_Omega in
    N m s.
    """

    k_alpha: float = 4.0
    alpha_x: float = 0.5
    alpha_f: float = 3.0
    stiffness_s2: float = 2.0
    feedback: PositionFeedback = PositionFeedback.OUTPUT
    gamma1_s: float = 0.01
    gamma2_s: float = 0.01
    gamma21_s: float = 0.01
    h2_m_s2: float = 3.0
    eps0: float = 0.1
    gamma3_s: float = 0.01
    gamma4_s: float = 0.01
    k_R_N_m: float = 13.05  # noqa: N815
    k_Omega_N_m_s: float = 0.783  # noqa: N815
    estimator: str = "paper"  # "paper" (eqs. pos6-pos10) or "kalman" (extension)
    kalman: KalmanEstimatorGains = KalmanEstimatorGains()
    thrust_law: ThrustLaw = ThrustLaw.PAPER

    @property
    def is_paper_form(self) -> bool:
        """True when nothing beyond the paper is switched on."""
        return self.stiffness_s2 == 2.0 and self.estimator == "paper"


ESTIMATORS = ("paper", "kalman")


def paper_gains_from_fields(f: Fields) -> PaperGains:
    """Read the ``paper:`` section of a gains file (every field range-checked)."""
    d = PaperGains()
    pos = f.section_of("position", {})
    flt = f.section_of("reference_filters", {})
    att_f = f.section_of("attitude_filter", {})
    att = f.section_of("attitude", {})
    est = f.section_of("estimator", {})
    kind = est.choice("type", ESTIMATORS, d.estimator)
    k = KalmanEstimatorGains()
    kalman = KalmanEstimatorGains(
        snap_psd=est.number("snap_psd", k.snap_psd, minimum=0, exclusive_minimum=True,
                            unit="m^2/s^7"),
        measurement_sigma_m=est.number("measurement_sigma_m", k.measurement_sigma_m,
                                       minimum=0, exclusive_minimum=True, unit="m"),
        yaw_acc_psd=est.number("yaw_acc_psd", k.yaw_acc_psd, minimum=0, exclusive_minimum=True),
        yaw_sigma_rad=est.number("yaw_sigma_rad", k.yaw_sigma_rad, minimum=0,
                                 exclusive_minimum=True, unit="rad"),
    )
    positive = {"minimum": 0.0, "exclusive_minimum": True}
    gains = PaperGains(
        k_alpha=pos.number("k_alpha", d.k_alpha, unit="1/s", **positive),
        alpha_x=pos.number("alpha_x", d.alpha_x, unit="1/s", **positive),
        alpha_f=pos.number("alpha_f", d.alpha_f, unit="1/s", **positive),
        stiffness_s2=pos.number("stiffness_s2", d.stiffness_s2, maximum=50.0, unit="1/s^2",
                                **positive),
        feedback=PositionFeedback(pos.choice("feedback", [m.value for m in PositionFeedback],
                                             d.feedback.value)),
        gamma1_s=flt.number("gamma1_s", d.gamma1_s, maximum=10.0, unit="s", **positive),
        gamma2_s=flt.number("gamma2_s", d.gamma2_s, maximum=10.0, unit="s", **positive),
        gamma21_s=flt.number("gamma21_s", d.gamma21_s, maximum=10.0, unit="s", **positive),
        h2_m_s2=flt.number("h2_m_s2", d.h2_m_s2, maximum=50.0, unit="m/s^2", **positive),
        eps0=flt.number("eps0", d.eps0, maximum=10.0, **positive),
        gamma3_s=att_f.number("gamma3_s", d.gamma3_s, maximum=10.0, unit="s", **positive),
        gamma4_s=att_f.number("gamma4_s", d.gamma4_s, maximum=10.0, unit="s", **positive),
        k_R_N_m=att.number("k_R_N_m", d.k_R_N_m, unit="N m", **positive),
        k_Omega_N_m_s=att.number("k_Omega_N_m_s", d.k_Omega_N_m_s, unit="N m s", **positive),
        estimator=kind,
        kalman=kalman,
        thrust_law=ThrustLaw(f.choice("thrust_law", [t.value for t in ThrustLaw],
                                      d.thrust_law.value)),
    )
    for section in (pos, flt, att_f, att, est):
        section.finish()
    return gains
