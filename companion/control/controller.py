"""What every controller is: the :class:`Controller` protocol, its diagnostics vocabulary, and
the factory that builds one by :class:`ControllerKind`.

The in-process simulator, the SITL flight and the real flight hold a controller through this
protocol only, so one object serves all three.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

from companion.control.gains import PaperGains
from companion.control.lee import LeeController, LeeGains, make_derivative_source
from companion.control.linalg3 import Mat3
from companion.control.paper_controller import PaperController
from companion.control.text_enum import TextEnum
from companion.control.thrust import ThrustLaw
from companion.control.types import (
    Command,
    Diagnostics,
    ReferenceDerivatives,
    ReferenceSample,
    VehicleState,
)


class ControllerKind(TextEnum):
    """The controllers ``companion sim`` / ``run`` can fly."""

    PAPER = "paper"  # the paper's controller (extensions selectable in its gains)
    LEE_EXACT = "lee-exact"  # Lee 2010 with the exact analytic derivatives
    LEE_FD = "lee-fd"  # finite differences of the samples
    LEE_FD_LPF = "lee-fd-lpf"  # low-pass filtered differences
    LEE_KF = "lee-kf"  # constant-jerk Kalman filter

    @property
    def derivative_source(self) -> str | None:
        """The Lee baseline's derivative source kind, None for the paper's controller."""
        return None if self is ControllerKind.PAPER else self.value.removeprefix("lee-")


class Controller(Protocol):
    """One control law: ``step`` maps the vehicle state and the newest reference sample
    (position and heading only) to a :class:`Command`."""

    name: str
    diagnostics: Diagnostics | None  # of the last step (None before the first)

    @property
    def description(self) -> dict[str, str | float]:
        """What it flies (``controller`` and its variant's settings), for summaries."""

    @property
    def guard_counts(self) -> dict[str, int]:
        """How often each discrete safeguard acted, for summaries."""

    @property
    def estimates(self) -> dict:
        """What it estimated online at the last step (e.g. a disturbance), for summaries."""

    def set_airborne(self, airborne: bool) -> None:
        """Whether the vehicle is in the air (estimates that the ground would bias are held
        while it is not); the in-process simulator never calls it (no ground: airborne)."""

    def reset(self) -> None:
        """Forget every filter state (a new flight, or a hand-over)."""

    def step(self, state: VehicleState, reference: ReferenceSample) -> Command:
        """One control step at ``state.t_s`` (vehicle clock)."""


@dataclass(frozen=True)
class ControllerGains:
    """The gains a controller is built from (a gains file's two sections)."""

    paper: PaperGains = field(default_factory=PaperGains)
    lee: LeeGains = field(default_factory=LeeGains)


def build_controller(kind: ControllerKind | str, mass_kg: float, inertia_kg_m2: Mat3,
                     gains: ControllerGains, control_period_s: float,
                     thrust_law: ThrustLaw | None = None,
                     exact_derivatives: Callable[[float], ReferenceDerivatives] | None = None,
                     max_thrust_N: float | None = None,  # noqa: N803
                     ) -> Controller:
    """The controller ``kind`` for a vehicle of ``mass_kg`` and ``inertia_kg_m2``.

    ``thrust_law`` overrides the gains' (None: the paper gains' own, ``lee`` for the
    baselines); ``exact_derivatives`` is the trajectory's, needed by ``lee-exact`` only;
    ``max_thrust_N`` the rotors' total thrust (N), for the paper controller's disturbance
    observer's anti-windup.
    """
    try:
        kind = ControllerKind(kind)
    except ValueError:
        names = ", ".join(k.value for k in ControllerKind)
        raise ValueError(f"unknown controller {kind!r} (one of {names})") from None
    if kind is ControllerKind.PAPER:
        paper = gains.paper
        if thrust_law is not None and thrust_law is not paper.thrust_law:
            paper = replace(paper, thrust_law=thrust_law)
        return PaperController(mass_kg, inertia_kg_m2, paper, control_period_s, max_thrust_N)
    source = make_derivative_source(kind.derivative_source, gains.lee, exact_derivatives)
    return LeeController(mass_kg, inertia_kg_m2, gains.lee, source,
                         thrust_law or ThrustLaw.LEE, name=kind.value)


__all__ = ["Controller", "ControllerGains", "ControllerKind", "Diagnostics", "build_controller"]
