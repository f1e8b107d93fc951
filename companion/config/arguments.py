"""Command-line parsing rules shared by ``companion`` and ``sitl-vehicle``.

:class:`StrictParser` is argparse with two fixes that matter when a typo can fly a vehicle:

- no abbreviations: an option must be spelled in full (argparse would otherwise read a
  mistyped or future option as another one, e.g. ``--wind`` as ``--window``);
- negative vectors as the docs write them: ``--standoff -2,0,0`` is read as
  ``--standoff=-2,0,0`` (argparse takes any word starting with ``-`` that is not a plain
  number for an option).
"""

from __future__ import annotations

import argparse
import re
from typing import Any

_NUMBER_LIST = re.compile(r"^-\d*\.?\d+(?:[eE][-+]?\d+)?(?:,-?\d*\.?\d+(?:[eE][-+]?\d+)?)+$")


def join_negative_vectors(argv: list[str]) -> list[str]:
    """``["--standoff", "-2,0,0"]`` -> ``["--standoff=-2,0,0"]``: a comma-separated list of
    numbers that starts with a minus is the previous option's value, never an option."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBER_LIST.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


class StrictParser(argparse.ArgumentParser):
    """argparse without abbreviations, reading negative vectors (module docstring); its
    subcommands' parsers are of the same class."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_args(self, args=None, namespace=None):
        import sys

        argv = list(sys.argv[1:] if args is None else args)
        return super().parse_args(join_negative_vectors(argv), namespace)


def add_realism_arguments(parser) -> None:
    """The realism options of sitl-vehicle and companion sim (``--wind``, ``--drag``,
    ``--mass-scale``, ``--inertia-scale``, ``--motor-lag-ms``, ``--latency-ms``,
    ``--sensor-noise``), read by ``sitl_model.realism_options.build_realism``, added to an
    argparse parser. Whether the motors lag at all by default (``--motor-lag`` /
    ``--no-motor-lag``) and the seed stay each command's own: their defaults differ."""
    parser.add_argument("--wind", default=None, metavar="N,E,D[,GUST]",
                        help="mean wind in NED m/s and optional gust strength m/s (1 sigma per "
                             "axis, time constant 2 s); it acts through drag, so the flown "
                             "vehicle needs some (--drag)")
    parser.add_argument("--drag", type=float, default=None, metavar="N_PER_M_S",
                        help="linear drag of the flown vehicle, N per m/s of air-relative "
                             "velocity (default: the vehicle file's; the wind acts through it)")
    parser.add_argument("--mass-scale", type=float, default=1.0, metavar="K",
                        help="true mass / vehicle-file mass (model mismatch: the controller "
                             "keeps the file's; default 1)")
    parser.add_argument("--inertia-scale", type=float, default=1.0, metavar="K",
                        help="true inertia / vehicle-file inertia (default 1)")
    parser.add_argument("--motor-lag-ms", type=float, default=None, metavar="MS",
                        help="time constant of the flown rotors' first-order speed lag (thrust "
                             "goes as speed squared), 0 to 500 ms; turns the lag on (default: "
                             "the vehicle file's motor_time_constant_s when the lag is on)")
    parser.add_argument("--latency-ms", type=float, default=0.0, metavar="MS",
                        help="transport latency of the state (sitl-vehicle: of everything it "
                             "sends), vehicle time, 0 to 1000 ms (default 0)")
    parser.add_argument("--sensor-noise", default=None, metavar="POS,VEL,ATT,GYRO",
                        help="noise of the published state, 1 sigma: m, m/s, rad, rad/s "
                             "(default none)")


def realism_options(args) -> dict[str, Any]:
    """The keyword arguments of ``build_realism`` from parsed :func:`add_realism_arguments`
    options (everything but the seed)."""
    return {"wind": args.wind, "drag": args.drag, "mass_scale": args.mass_scale,
            "inertia_scale": args.inertia_scale, "motor_lag_ms": args.motor_lag_ms,
            "latency_ms": args.latency_ms,
            "sensor_noise": args.sensor_noise}
