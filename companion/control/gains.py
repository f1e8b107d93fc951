"""Gains of the paper's controller and the estimator settings, as frozen dataclasses.

Pure: no file I/O (gains files are read by :mod:`companion.config.gains`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from companion.control.position import PositionFeedback
from companion.control.text_enum import TextEnum
from companion.control.thrust import ThrustLaw


class Estimator(TextEnum):
    """How the paper's controller estimates the reference's derivatives."""

    PAPER = "paper"  # the paper's derivative filters, eqs. (pos6)-(pos10)
    KALMAN = "kalman"  # extension: a constant-jerk Kalman filter on the samples


@dataclass(frozen=True)
class KalmanSettings:
    """A constant-jerk Kalman filter on the reference samples: the extension estimator of the
    paper's controller and the ``lee-kf`` baseline's derivative source use this one class."""

    snap_psd: float = 50.0  # white snap power spectral density, m^2/s^7
    measurement_sigma_m: float = 0.002
    yaw_acc_psd: float = 1.0  # PSD of the yaw jerk, rad^2/s^5
    yaw_sigma_rad: float = 0.01


@dataclass(frozen=True)
class PaperGains:
    """Everything the paper's controller needs besides the vehicle's mass and inertia.

    Units: k_alpha, alpha_x, alpha_f in 1/s (as used in eqs. pos2-pos5 with tanh of metres);
    stiffness in 1/s^2 (the paper fixes 2); gammas in s; h2 in m/s^2; k_R in N m; k_Omega in
    N m s. ``rate_yaw_gain_per_s`` (1/s): the yaw gain of the attitude feedback with body-rate
    output (roll and pitch use k_R / k_Omega; docs/paper-notes.md, "Body-rate output").
    ``saturation_length_m`` (m): the extension's length scale ``l`` of the position loop's
    ``tanh(e_x / l)`` (1 = the paper's ``tanh(e_x)``; docs/paper-notes.md, "eq. (pos5):
    saturation length"). ``disturbance_bandwidth_per_s`` (1/s): the extension's disturbance observer
    (:mod:`companion.control.disturbance`), 0 = off (the paper); ``disturbance_bound_m_s2``
    the largest estimate it keeps.
    """

    k_alpha: float = 4.0
    alpha_x: float = 0.5
    alpha_f: float = 3.0
    stiffness_s2: float = 2.0
    saturation_length_m: float = 1.0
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
    rate_yaw_gain_per_s: float = 0.5
    estimator: Estimator = Estimator.PAPER
    kalman: KalmanSettings = field(default_factory=KalmanSettings)
    thrust_law: ThrustLaw = ThrustLaw.PAPER
    disturbance_bandwidth_per_s: float = 0.0
    disturbance_bound_m_s2: float = 3.0

    @property
    def estimates_disturbance(self) -> bool:
        return self.disturbance_bandwidth_per_s > 0.0

    @property
    def is_paper_form(self) -> bool:
        """True when nothing beyond the paper is switched on."""
        return (self.stiffness_s2 == 2.0 and self.saturation_length_m == 1.0
                and self.estimator is Estimator.PAPER and not self.estimates_disturbance)
