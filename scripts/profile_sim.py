"""Where ``companion sim``'s time goes: one flight's split by part of the loop, or its profile.

The split times each part of ``run_simulation``'s step (the physics' state, wrench and
advance; the reference sample; the controller step; the true reference; the metrics) by
wrapping those methods with a clock, which adds about 0.1 us a call: the parts' sum is a
little above the unwrapped flight's wall time, printed first. ``--profile N`` runs cProfile
instead and prints its top N entries by own time (cProfile slows small calls several-fold;
read its shares, not its times). The first line says which build ran: the installed package's
(``pip install .`` compiles the hot modules, ``pip install -e .`` runs them interpreted;
``companion --version`` tells).

    python scripts/profile_sim.py [--controller paper] [--reference figure8] [--duration 30]
                                  [--repeat 3] [--profile 30]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time


def _flight(controller: str, reference: str, duration_s: float) -> dict:
    from companion.config.gains import load_gains
    from companion.control.controller import ControllerKind
    from companion.reference import load_trajectory
    from companion.tools.sim import SimConfig, run_simulation
    from companion.vehicle import load_vehicle

    return run_simulation(load_vehicle("f450"), load_gains("default"),
                          load_trajectory(reference),
                          SimConfig(controller=ControllerKind(controller),
                                    duration_s=duration_s)).metrics


def _timed_parts() -> tuple[dict[str, float], list]:
    """Wrap the loop's calls with a clock; returns the totals (s) and the undo list."""
    from companion.control.lee import LeeController
    from companion.control.paper_controller import PaperController
    from companion.records.tracking import TrackingMetrics
    from companion.reference.sampler import SampledReference
    from companion.reference.trajectories import SinusoidTrajectory
    from sitl_model.physics import MultirotorPhysics

    totals: dict[str, float] = {}
    undo = []
    clock = time.perf_counter

    def wrap(cls, name: str, part: str) -> None:
        original = getattr(cls, name)
        totals[part] = 0.0

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return original(*args, **kwargs)
            finally:
                totals[part] += clock() - t0

        setattr(cls, name, timed)
        undo.append((cls, name, original))

    for cls, name, part in (
            (MultirotorPhysics, "vehicle_state", "physics: state"),
            (MultirotorPhysics, "set_wrench", "physics: set_wrench"),
            (MultirotorPhysics, "advance", "physics: advance"),
            (SampledReference, "sample", "reference: sample"),
            (PaperController, "step", "controller: step"),
            (LeeController, "step", "controller: step"),
            (SinusoidTrajectory, "derivatives", "truth: derivatives"),
            (TrackingMetrics, "add", "metrics: add")):
        wrap(cls, name, part)
    return totals, undo


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="paper",
                        help="paper, lee-exact, lee-fd, lee-fd-lpf or lee-kf (default paper)")
    parser.add_argument("--reference", default="figure8",
                        help="a built-in sinusoid trajectory (default figure8)")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s (default 30)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="flights; the median is printed (default 3)")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="print cProfile's top N entries instead of the split")
    args = parser.parse_args(argv)
    if args.profile:
        profile = cProfile.Profile()
        profile.enable()
        _flight(args.controller, args.reference, args.duration)
        profile.disable()
        pstats.Stats(profile).sort_stats("tottime").print_stats(args.profile)
        return 0
    walls = [_flight(args.controller, args.reference, args.duration)["wall_time_s"]
             for _ in range(args.repeat)]
    wall = statistics.median(walls)
    from companion.tools.build_info import build_description

    print(build_description())
    print(f"{args.controller} on {args.reference}, {args.duration:g} s: wall {wall:.3f} s "
          f"(median of {args.repeat}), {args.duration / wall:.1f}x real time")
    splits = []
    for _ in range(args.repeat):
        totals, undo = _timed_parts()
        try:
            metrics = _flight(args.controller, args.reference, args.duration)
        finally:
            for cls, name, original in reversed(undo):
                setattr(cls, name, original)
        splits.append((metrics["wall_time_s"], totals, metrics["control_steps"]))
    wrapped_wall, totals, steps = sorted(splits, key=lambda s: s[0])[len(splits) // 2]
    print(f"split of the median wrapped flight ({wrapped_wall:.3f} s, {steps} steps):")
    for part, seconds in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {part:<22} {seconds * 1e3:8.1f} ms {seconds / steps * 1e6:7.2f} us/step "
              f"{100.0 * seconds / wrapped_wall:5.1f} %")
    rest = wrapped_wall - sum(totals.values())
    print(f"  {'the loop itself':<22} {rest * 1e3:8.1f} ms {rest / steps * 1e6:7.2f} us/step "
          f"{100.0 * rest / wrapped_wall:5.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
