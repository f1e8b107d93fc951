"""--gains auto: gains from what reference inspect measures, within Lemma 1; inspect's advice
agreeing with companion gains check; the rate warning for named gains; live targets measured
over their first seconds (companion/tools/auto_gains.py, companion/tools/preflight.py)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import threading
import time

import numpy as np
import pytest

from companion.cli.main import main
from companion.config.gains import load_gains
from companion.reference import circle_trajectory
from companion.reference.pose_log import PoseLog
from companion.tools import auto_gains, preflight
from companion.tools.gains_check import check_gains
from companion.tools.reference_inspect import inspect_poses, inspect_trajectory, sample_trajectory
from companion.vehicle import load_vehicle


@pytest.fixture(scope="module")
def f450():
    return load_vehicle("f450")


def smooth_step(tau: float) -> float:
    tau = min(max(tau, 0.0), 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def takeoff_hover_land_csv(path, rate_hz: float = 10.0):
    """A log at ``rate_hz``: 1 s on the ground, a smooth rise to 2 m in 4 s, 10 s of hover
    with a small circle (10 cm) and a slow heading swing, a descent in 4 s, 1 s on the ground."""
    lines = ["time_s,north_m,east_m,down_m,yaw_rad"]
    w = 2 * math.pi / 5
    for i in range(int(20 * rate_hz) + 1):
        t = i / rate_hz
        alt = 2.0 * smooth_step((t - 1.0) / 4.0) - 2.0 * smooth_step((t - 15.0) / 4.0)
        th = t - 5.0
        env = smooth_step(th) * smooth_step(10.0 - th) if 0.0 <= th <= 10.0 else 0.0
        lines.append(f"{t:.4f},{0.1 * env * math.sin(w * th):.4f},"
                     f"{0.1 * env * (1 - math.cos(w * th)):.4f},{-alt:.4f},"
                     f"{0.1 * env * math.sin(w * th / 2):.4f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _fast_circle(acc_m_s2: float, rate_hz: float = 50.0, radius_m: float = 1.5) -> PoseLog:
    period = 2 * math.pi / math.sqrt(acc_m_s2 / radius_m)
    return sample_trajectory(circle_trajectory(radius_m, period), 20.0, rate_hz)


def _lemma1(report) -> dict:
    return next(c for c in report["conditions"] if c["name"] == "Lemma 1")


def test_fit_lemma1_keeps_lowers_or_caps():
    kept = auto_gains.fit_lemma1(4.0, 1.0, 0.1, 2.0)
    assert kept["k_alpha"] == 4.0 and kept["h2_m_s2"] == 1.0 and kept["note"] is None
    lowered = auto_gains.fit_lemma1(4.5, 3.5, 0.1, 2.0)  # bound 4.14: 4.5 does not fit
    assert auto_gains.K_ALPHA_MIN <= lowered["k_alpha"] < auto_gains.lemma1_k_alpha_max(
        3.5, 0.1, 2.0) - 0.1
    assert lowered["h2_m_s2"] == 3.5 and "lowered" in lowered["note"]
    capped = auto_gains.fit_lemma1(4.0, 9.8, 0.1, 2.0)  # no k_alpha >= 3 fits 9.8 m/s^2
    assert capped["k_alpha"] == 4.0 and capped["h2_m_s2"] < 9.8
    assert capped["k_alpha"] < auto_gains.lemma1_k_alpha_max(capped["h2_m_s2"], 0.1, 2.0)
    assert "--speed-factor" in capped["note"] and 0 < capped["speed_factor_max"] < 1


def test_the_rule_follows_rate_noise_and_jitter():
    assert auto_gains.recommend(250.0, 0.0, 0.0)[0] == "default"
    assert auto_gains.recommend(100.0, 0.0, 0.0)[0] == "noisy-extended-2mm"
    assert auto_gains.recommend(250.0, 0.0, 0.5)[0] == "noisy-extended-2mm"  # jittery
    assert auto_gains.recommend(30.0, 0.002, 0.2)[0] == "noisy-extended-2mm"
    assert auto_gains.recommend(30.0, 0.01, 0.2)[0] == "noisy-extended-10mm"
    name, why = auto_gains.recommend(10.0, 0.0, 0.0)
    assert "10.0 Hz" in why and "200 Hz" in why


def test_inspect_suggests_clean_presets_for_noise_free_paths_without_a_lemma1_warning(f450):
    """The issue: noisy presets for noise-free paths, then a warning that the preset breaks
    Lemma 1. A clean path now gets the clean-sample preset (and, below 200 Hz, the extension
    beside it); a path fast enough to break the preset's k_alpha gets one that fits."""
    for rate in (50.0, 250.0):
        s = inspect_trajectory("figure8", 30.0, rate)["suggestions"]
        assert s["preset"] == "default" and "clean" in s["preset_note"]
        assert (s["extension_preset"] is None) == (rate >= auto_gains.CLEAN_MIN_RATE_HZ)
        assert s["auto"]["preset"] == ("default" if rate >= 200 else "noisy-extended-2mm")
    r = inspect_poses(_fast_circle(3.3), f450)  # measured h2 3.3: the old advice warned
    s = r["suggestions"]
    measured = r["bounds"]["h2"]["value"]
    assert measured == pytest.approx(3.3, rel=0.05)
    assert not any("Lemma 1" in w for w in r["warnings"])
    assert s["k_alpha"] < load_gains(s["preset"]).paper.k_alpha  # lowered to fit
    paper = dataclasses.replace(load_gains(s["preset"]).paper, k_alpha=s["k_alpha"])
    for h2 in (measured, s["h2_m_s2"]):  # gains check agrees: Lemma 1 holds
        assert _lemma1(check_gains(f450, paper, h2_m_s2=h2))["holds"]
    wild = inspect_poses(_fast_circle(9.0))  # beyond what any k_alpha allows: what to change
    assert any("Lemma 1" in w and "--speed-factor" in w for w in wild["warnings"])


@pytest.mark.parametrize("acc", [0.5, 2.5, 3.3])
def test_auto_gains_keep_lemma1_for_the_measured_h2(acc, f450):
    choice, r = auto_gains.for_poses(_fast_circle(acc, rate_hz=30.0), f450)
    measured = r["bounds"]["h2"]["value"]
    paper = choice.gains.paper
    assert paper.h2_m_s2 >= measured
    assert paper.k_alpha < auto_gains.lemma1_k_alpha_max(measured, paper.eps0,
                                                         paper.stiffness_s2)
    assert _lemma1(check_gains(f450, paper))["holds"]
    assert choice.info["preset"] == "noisy-extended-2mm"
    assert paper.kalman.measurement_sigma_m == auto_gains.KALMAN_MIN_SIGMA_M
    assert choice.info["constants"]["h2_m_s2"] == paper.h2_m_s2
    assert len(choice.lines) == 2 and "Lemma 1" in choice.lines[1]


def test_rate_warning_for_gains_built_for_faster_samples():
    text = auto_gains.rate_warning(load_gains("default"), 10.0)
    assert "10.0 Hz" in text and "250 Hz" in text and "default" in text
    assert auto_gains.rate_warning(load_gains("default"), 250.0) is None
    assert auto_gains.rate_warning(load_gains("noisy-paper-2mm"), 30.0) is None
    assert auto_gains.rate_warning(load_gains("noisy-paper-2mm"), 10.0) is not None
    assert auto_gains.rate_warning(load_gains("noisy-extended-2mm"), 10.0) is None
    assert auto_gains.rate_warning(load_gains("noisy-extended-2mm"), 3.0) is not None


def test_sim_flies_a_10hz_takeoff_hover_land_log_with_default_options(tmp_path, capsys):
    """The goal: default options on a 10 Hz log, RMS <= 3 cm and max <= 10 cm (the default
    gains diverge on it)."""
    log = takeoff_hover_land_csv(tmp_path / "thl10.csv")
    assert main(["sim", "--reference", str(log), "--json"]) == 0
    out, err = capsys.readouterr()
    m = json.loads(out.strip().splitlines()[-1])
    assert m["gains_auto"]["preset"] == "noisy-extended-2mm" and m["gains"].startswith("auto")
    assert m["rms_position_error_m"] <= 0.03 and m["max_position_error_m"] <= 0.10
    assert m["min_thrust_cmd_N"] > 0 and not m["diverged"]
    said = [line for line in err.splitlines() if "gains auto" in line]
    assert len(said) == 2, err  # what was chosen, and why
    assert "noisy-extended-2mm" in said[0] and "measurement sigma" in said[0]
    why = said[1]
    assert "10.0 Hz" in why and "under the 200 Hz" in why, why  # the measured rate decided
    # the chosen k_alpha is stated within Lemma 1's bound for the measured h2
    k_alpha, bound = (float(v) for v in
                      re.search(r"k_alpha ([\d.]+) < ([\d.]+) 1/s", why).groups())
    assert k_alpha < bound, why


def test_named_gains_win_with_a_warning_when_far_too_slow(tmp_path, capsys):
    log = takeoff_hover_land_csv(tmp_path / "thl10.csv")
    assert main(["sim", "--reference", str(log), "--gains", "default", "--duration", "1",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out.strip().splitlines()[-1])["gains_auto"] is None
    assert "far below the 250 Hz" in err and "gains auto:" not in err
    assert main(["sim", "--reference", str(log), "--gains", "noisy-extended-2mm", "--duration",
                 "1", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out.strip().splitlines()[-1])["gains"].endswith("noisy-extended-2mm.yaml")
    assert err == ""


def test_builtins_keep_the_vehicles_gains_and_auto_keeps_its_attitude_gains(tmp_path, capsys):
    assert main(["sim", "--reference", "hover", "--duration", "1", "--json"]) == 0
    out, err = capsys.readouterr()
    m = json.loads(out.strip().splitlines()[-1])
    assert m["gains"].endswith("default.yaml") and m["gains_auto"] is None and err == ""
    lee = load_vehicle("lee2010")
    from companion.reference.sources import load_reference

    replay = load_reference(str(takeoff_hover_land_csv(tmp_path / "thl10.csv")))
    prepared = preflight.choose_gains(lee, replay, None, rate_hz=250.0)
    own = load_gains("lee2010")
    assert prepared.gains.paper.k_R_N_m == own.paper.k_R_N_m  # scaled with the inertia
    assert prepared.gains.paper.estimator.value == "kalman"


def test_gains_check_checks_what_auto_chose(tmp_path, capsys):
    log = takeoff_hover_land_csv(tmp_path / "thl10.csv")
    assert main(["gains", "check", "--gains", "auto", "--reference", str(log), "--json"]) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert _lemma1(report)["holds"] and report["h2_m_s2"] == 1.0
    assert "gains auto" in err and "covers it" in err


class _Watched:
    """A live target's stand-in: ``watch`` returns what came in its first seconds."""

    def __init__(self, poses):
        self.poses = poses

    def watch(self, seconds):
        return self.poses


def test_live_target_from_its_first_seconds_or_the_stated_default():
    rng = np.random.default_rng(4)
    poses = sample_trajectory(circle_trajectory(), 3.0, 30.0, noise_m=0.002,
                              jitter_fraction=0.2, rng=rng)
    choice = auto_gains.for_live_target(_Watched(poses))
    assert choice.info["preset"] == "noisy-extended-2mm"
    preset_h2 = load_gains("noisy-extended-2mm").paper.h2_m_s2
    assert choice.gains.paper.h2_m_s2 >= preset_h2  # its future is unseen: the preset's at least
    assert choice.gains.paper.kalman.measurement_sigma_m == pytest.approx(0.002, rel=0.3)
    assert "its first" in choice.info["why"] and "unseen" in choice.info["why"]
    for nothing in (None, poses.slice(np.arange(5))):
        fallback = auto_gains.for_live_target(_Watched(nothing))
        assert fallback.info["preset"] == auto_gains.LIVE_DEFAULT_PRESET
        assert "30 Hz" in fallback.lines[1] and "pose(s)" in fallback.lines[1]
        assert fallback.gains.paper.kalman.measurement_sigma_m == 0.002


def _watch_live_target(send_once, seconds: float = 1.0):
    """A LiveTarget of system 2 fed at 30 Hz by ``send_once(mav, t_s)`` from another socket:
    (the poses it took over ``seconds``, the position message kind it flies)."""
    from sitl_harness import free_udp_port

    from companion.link.mavlink2 import mavutil
    from companion.reference.live_target import LiveTarget

    port = free_udp_port()
    sender = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=2,
                                        dialect="common")
    halt = threading.Event()

    def send():
        t0 = time.monotonic()
        while not halt.is_set():
            send_once(sender.mav, time.monotonic() - t0)
            time.sleep(1 / 30)

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    try:
        target = LiveTarget(f"udpin:127.0.0.1:{port}", 2, timeout_s=5.0)
        try:
            return target.watch(seconds), target.position_kind
        finally:
            target.close()
    finally:
        halt.set()
        thread.join(2.0)
        sender.close()


def test_live_target_watch_keeps_the_poses_as_they_arrive():
    def walk_north(mav, t):
        mav.local_position_ned_send(int(t * 1000) + 1, 0.5 * t, 0.0, -2.0, 0.5, 0.0, 0.0)

    poses, _ = _watch_live_target(walk_north)
    assert poses is not None and 20 <= len(poses) <= 40
    rate = 1.0 / float(np.median(np.diff(poses.times_s)))
    assert rate == pytest.approx(30.0, rel=0.3)
    assert np.all(np.diff(poses.pos_ned_m[:, 0]) >= 0)  # walking north, in order


def test_a_live_target_sending_local_and_global_positions_is_flown_from_one_of_them():
    """PX4 sends LOCAL_POSITION_NED (about home) and GLOBAL_POSITION_INT (taken about its
    first fix): mixing them would jump between two origins. LOCAL_POSITION_NED is kept."""

    def both(mav, t):  # 5 m north of home, walking north; the global fix says the same place
        ms, north = int(t * 1000) + 1, 5.0 + 0.5 * t
        mav.global_position_int_send(
            ms, 473977418 + int(north / 6378137.0 * 180 / math.pi * 1e7), 85455939, 490000,
            2000, 50, 0, 0, 0)
        mav.local_position_ned_send(ms, north, 0.0, -2.0, 0.5, 0.0, 0.0)

    poses, kind = _watch_live_target(both)
    assert kind == "LOCAL_POSITION_NED"
    assert poses is not None and 20 <= len(poses) <= 40  # one pose per local message
    north = poses.pos_ned_m[:, 0]
    assert np.all(north > 5.0) and np.all(np.diff(north) >= 0)  # never the global frame's 0
