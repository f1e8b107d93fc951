"""Noisy, low-rate references: the paper's controller against lee-kf and the extension.

Scenarios: circle and target sampled at 30 Hz with +-20 % jitter and white noise of 2 mm and
10 mm (F450, 250 Hz control, 30 s, errors against the true path for t >= 5 s). For each
scenario each method is flown with a few constant sets and the best is reported.

    python scripts/noisy_references.py [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from companion.control.position import PositionFeedback
from companion.gains_file import load_gains
from companion.reference import load_trajectory
from companion.sim import SimConfig, run_simulation
from sitl_model.vehicle import load_vehicle


def paper_variants(base):
    for gf in (0.02, 0.05, 0.1):
        for ga in (0.02, 0.05):
            yield f"paper gf={gf} ga={ga}", replace(
                base, gamma1_s=gf, gamma2_s=gf, gamma21_s=gf, gamma3_s=ga, gamma4_s=ga)


def extension_variants(base):
    for psd, sigma in ((5.0, 0.002), (1.0, 0.01), (20.0, 0.002)):
        for stiffness in (2.0, 4.0):
            yield f"ext kf psd={psd} sigma={sigma} k_x={stiffness}", replace(
                base, estimator="kalman", feedback=PositionFeedback.VELOCITY,
                stiffness_s2=stiffness, k_alpha=min(4.5, 9.81 - 3.2 - stiffness - 0.1),
                gamma21_s=0.02, gamma3_s=0.02, gamma4_s=0.02,
                kalman=replace(base.kalman, snap_psd=psd, measurement_sigma_m=sigma))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    vehicle, gains = load_vehicle("f450"), load_gains("default")
    rows = []
    for ref in ("circle", "target"):
        for noise in (0.002, 0.01):
            config = SimConfig(duration_s=args.duration, reference_rate_hz=30.0,
                               reference_jitter=0.2, reference_noise_m=noise, seed=1)
            best = {}
            trials = [("lee-kf", "lee-kf", gains)]
            for psd, sigma in ((1.0, 0.01), (20.0, 0.002), (5.0, 0.002)):
                lee = replace(gains.lee, kalman_snap_psd=psd, kalman_measurement_sigma_m=sigma)
                trials.append((f"lee-kf psd={psd} sigma={sigma}", "lee-kf",
                               replace(gains, lee=lee)))
            trials += [(n, "paper", replace(gains, paper=p))
                       for n, p in paper_variants(gains.paper)]
            trials += [(n, "paper", replace(gains, paper=p))
                       for n, p in extension_variants(gains.paper)]
            for label, controller, g in trials:
                m = run_simulation(vehicle, g, load_trajectory(ref),
                                   replace(config, controller=controller)).metrics
                family = label.split()[0]
                score = m["rms_position_error_m"] if not m["diverged"] else float("inf")
                if family not in best or score < best[family][0]:
                    best[family] = (score, label, m["min_thrust_cmd_N"])
            for family, (score, label, min_thrust) in best.items():
                rows.append({"reference": ref, "noise_m": noise, "method": family,
                             "best_constants": label, "rms_position_error_m": score,
                             "min_thrust_cmd_N": min_thrust})
                if not args.json:
                    print(f"{ref:7} {noise * 1000:4.0f} mm  {family:7} rms {score * 100:7.2f} cm"
                          f"  min thrust {min_thrust:6.2f} N  ({label})", flush=True)
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
