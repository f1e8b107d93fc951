"""`sitl-vehicle bench`'s lockstep figures run end to end (the figures are for people; here
only that they are there, finite, and consistent with each other)."""

from __future__ import annotations

import math

from sitl_model.bench import lockstep_against_udp, udp_round_trip


def test_raw_udp_round_trip_is_a_positive_time():
    us = udp_round_trip(cycles=200, warmup=20)
    assert math.isfinite(us) and us > 0.0


def test_lockstep_cycle_is_reported_against_the_raw_round_trip():
    figures = lockstep_against_udp(duration_s=3.0, udp_cycles=200)
    for name in ("lockstep_realtime_factor", "lockstep_cycle_us", "lockstep_client_us",
                 "lockstep_vehicle_and_link_us", "udp_round_trip_us",
                 "udp_round_trip_us_before", "udp_round_trip_us_after",
                 "lockstep_cycle_over_udp_round_trip"):
        assert math.isfinite(figures[name]) and figures[name] > 0.0, (name, figures[name])
    assert figures["lockstep_sim_s"] >= 2.9  # the flight was flown through, tick by tick
    assert math.isclose(figures["lockstep_client_us"] + figures["lockstep_vehicle_and_link_us"],
                        figures["lockstep_cycle_us"])
    assert math.isclose(figures["lockstep_cycle_over_udp_round_trip"],
                        figures["lockstep_cycle_us"] / figures["udp_round_trip_us"])
