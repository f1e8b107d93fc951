"""The hover-thrust estimate in closed loop on the built-in SITL (lockstep, separate processes
over UDP): a vehicle 20 % heavier than its file (``--mass-scale 1.2``, so its true hover
thrust is 1.2 x the file's 0.433) flown with body-rate output. With the estimate on the
altitude error after settling vanishes and the estimate lands on the true hover value; off,
the file's thrust map leaves the vehicle sagging below the reference, and the estimate,
still observed, says by how much the file is off. And the SITL serves the hover parameter
its own vehicle file implies."""

from __future__ import annotations

import csv

import pytest
from flight_harness import companion, finish, start_sitl, stop
from sitl_harness import free_udp_port

from companion.config.files import ConfigError
from companion.link.autopilot_modes import AutopilotKind
from companion.vehicle import load_vehicle
from companion.vehicle.normalization import file_hover_thrust
from sitl_model.links import LinkSet
from sitl_model.realism import perturbed_vehicle
from sitl_model.sitl import SitlConfig, SitlVehicle

F450 = load_vehicle("f450")
FILE_HOVER = file_hover_thrust(F450)
MASS_SCALE = 1.2


@pytest.mark.parametrize("profile, name", [("px4", "MPC_THR_HOVER"),
                                           ("ardupilot", "MOT_THST_HOVER")])
def test_the_sitl_reports_the_hover_thrust_of_its_vehicle_file(profile, name, tmp_path):
    """m g / F_max of the file, not of the mass-scaled body: what the SITL's own position
    controller feeds forward; --params sets it like any parameter."""
    true_body = perturbed_vehicle(F450, MASS_SCALE)
    sim = SitlVehicle(F450, LinkSet([]), SitlConfig(profile=AutopilotKind(profile)),
                      true_vehicle=true_body)
    params = sim.autopilot.params
    assert params[name] == pytest.approx(FILE_HOVER, rel=1e-12)
    assert params[name] == pytest.approx(sim.autopilot.hover_thrust, rel=1e-12)
    path = tmp_path / "params.yaml"
    path.write_text(f"{name}: 0.5\n")
    params.load_file(path)
    assert params[name] == 0.5
    path.write_text(f"{name}: 0.95\n")  # beyond both autopilots' range (0.8)
    with pytest.raises(ConfigError, match=rf"{name} = 0.95 outside \[0.\d+, 0.8\]"):
        params.load_file(path)


def _fly(estimate: str, tmp_path):
    port = free_udp_port()
    sitl = start_sitl("--autopilot-version", "1.15.4", "--mass-scale", str(MASS_SCALE),
                      ports=[port])
    proc = companion("--connect", f"udpin:127.0.0.1:{port}", "--arm", "--land-at-end",
                     "--output", "rates", "--reference", "hover", "--duration", "8",
                     "--hover-thrust-estimate", estimate, tmp_path=tmp_path / estimate)
    return sitl, proc


def _logged_hover(path) -> list[float]:
    with open(path, newline="") as f:
        return [float(row["hover_thrust_est"]) for row in csv.DictReader(f)]


def test_the_estimate_removes_the_altitude_error_of_a_heavier_vehicle(tmp_path):
    true_hover = perturbed_vehicle(F450, MASS_SCALE).weight_N / (F450.weight_N / FILE_HOVER)
    flights = {e: _fly(e, tmp_path) for e in ("on", "off")}  # side by side: half the time
    results = {}
    try:
        for estimate, (_sitl, proc) in flights.items():
            results[estimate] = finish(proc, timeout=120)
    finally:
        for sitl, proc in flights.values():
            if proc.poll() is None:
                proc.kill()
            stop(sitl)
    for estimate, (code, summary, err) in results.items():
        assert code == 0, (estimate, err)
        assert summary["end_reason"] == "reference ended" and summary["output"] == "rates"
        # started from the SITL's MPC_THR_HOVER, which is the file's value (float32 on the wire)
        assert summary["hover_thrust_source"] == "MPC_THR_HOVER (px4)"
        assert summary["hover_thrust_start"] == pytest.approx(FILE_HOVER, rel=1e-6)
        assert summary["hover_thrust_file"] == pytest.approx(FILE_HOVER, rel=1e-12)
        # learnt in the air: within 1 % of the true hover thrust of the heavier body
        assert summary["hover_thrust_final"] == pytest.approx(true_hover, rel=0.01), estimate
        assert summary["hover_thrust_max"] <= true_hover * 1.02
        assert summary["hover_thrust_updates"] > 40 and summary["hover_thrust_bound_hits"] == 0
        assert 0.0 < summary["hover_thrust_gated_share"] < 0.5  # the takeoff and the settling
        logged = _logged_hover(summary["control_log"])
        assert logged[0] == pytest.approx(FILE_HOVER, rel=1e-6)
        assert logged[-1] == pytest.approx(summary["hover_thrust_final"], rel=1e-9)
    on, off = results["on"][1], results["off"][1]
    assert on["hover_thrust_estimate"] == "on"
    assert off["hover_thrust_estimate"] == "off (observed, not applied)"
    # the position error over t >= 5 s of tracking: the hover's altitude error
    assert off["rms_position_error_m"] > 0.3  # 20 % too little thrust: 0.38 m low
    assert on["rms_position_error_m"] < 0.02
    assert on["rms_position_error_m"] < off["rms_position_error_m"] / 10.0
