"""Soft-string torque and drag (issue 13.2) against closed forms, Well A's numbers, the CLI."""
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring.torque_drag import OPERATIONS, element_nodes, soft_string, torque_drag
from drillstring.wellpath import minimum_curvature

ROOT = Path(__file__).resolve().parents[1]
WELL_A = ROOT / "examples" / "cases" / "well_a.toml"
G = 9.81


def case(survey, bit_depth, components, **well):
    return DrillStringParams(well={"survey": survey, "bit_depth": bit_depth, **well},
                             string={"components": components})


def test_vertical_hanging_weight_is_the_buoyed_weight_of_each_component():
    comps = [{"name": "collars", "length": 200.0, "outer_diameter": 0.1651, "inner_diameter": 0.0714},
             {"name": "hwdp", "length": 300.0, "outer_diameter": 0.127, "inner_diameter": 0.0762,
              "linear_mass": 73.5, "density": 7800.0},
             {"name": "pipe", "outer_diameter": 0.127, "inner_diameter": 0.1086, "linear_mass": 29.0}]
    p = case([[0, 0, 0], [3500, 0, 0]], 3000.0, comps, mud_density=1300.0, casing_shoe_depth=1200.0)
    r = torque_drag(p, element_length=7.0)
    rho = DrillStringParams().material.density
    a_collar = math.pi / 4 * (0.1651 ** 2 - 0.0714 ** 2)
    expected = G * (rho * a_collar * 200.0 * (1 - 1300 / rho) + 73.5 * 300.0 * (1 - 1300 / 7800)
                    + 29.0 * 2500.0 * (1 - 1300 / rho))
    for op in OPERATIONS:           # straight vertical hole: no contact, so no drag and no torque
        assert r.hook_load(op) == pytest.approx(expected, rel=1e-12)
        assert r.surface_torque(op) == 0.0
        assert np.abs(r.normal_force[op]).max() < 1e-9
    assert r.info["buoyed_weight"] == pytest.approx(expected, rel=1e-12)
    # tension along the string: the buoyed weight below each point
    i = int(np.argmin(abs(r.md - 2800.0)))
    assert r.tension["static"][i] == pytest.approx(G * rho * a_collar * 200.0 * (1 - 1300 / rho), rel=1e-12)


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 90.0])
def test_straight_inclined_hole_pick_up_slack_off_and_torque(theta_deg):
    th = math.radians(theta_deg)
    L, mu, mu_c = 1800.0, 0.3, 0.2
    comps = [{"name": "pipe", "outer_diameter": 0.127, "inner_diameter": 0.1086, "contact_diameter": 0.168}]
    p = case([[0, theta_deg, 40.0], [2000, theta_deg, 40.0]], L, comps, mud_density=1150.0,
             open_friction_static=0.4, open_friction_kinetic=mu, hole_diameter=0.2159)
    c = p.components[0]
    w = c.linear_mass * G * c.buoyancy_factor
    r = torque_drag(p, element_length=10.0)
    assert r.hook_load("static") == pytest.approx(w * L * math.cos(th), rel=1e-12, abs=1e-6)
    assert r.hook_load("rotating_off_bottom") == pytest.approx(w * L * math.cos(th), rel=1e-12, abs=1e-6)
    assert r.hook_load("pick_up") == pytest.approx(w * L * (math.cos(th) + mu * math.sin(th)), rel=1e-12)
    assert r.hook_load("slack_off") == pytest.approx(w * L * (math.cos(th) - mu * math.sin(th)), rel=1e-12,
                                                     abs=1e-6)
    # rotating: mu N r with the contact radius (the tool joints' 0.168/2), not the body's
    assert r.surface_torque("rotating_off_bottom") == pytest.approx(mu * w * L * math.sin(th) * 0.084, rel=1e-12,
                                                                    abs=1e-9)
    np.testing.assert_allclose(r.normal_force["static"], w * math.sin(th), rtol=1e-12, atol=1e-9)
    # cased above the shoe, open below
    q = torque_drag(p.replace(**{"well.casing_shoe_depth": 700.0, "well.cased_friction_static": 0.25,
                                 "well.cased_friction_kinetic": mu_c}), element_length=10.0)
    drag = w * math.sin(th) * (mu_c * 700.0 + mu * 1100.0)
    assert q.hook_load("pick_up") == pytest.approx(w * L * math.cos(th) + drag, rel=1e-12)
    assert q.hook_load("slack_off") == pytest.approx(w * L * math.cos(th) - drag, rel=1e-12, abs=1e-6)
    assert q.surface_torque("rotating_off_bottom") == pytest.approx(drag * 0.084, rel=1e-12, abs=1e-9)


def _build_tangents(angle_deg=90.0, arc=900.0, ds=1.0):
    path = minimum_curvature([0.0, arc], [0.0, angle_deg], [0.0, 0.0])
    md = element_nodes([], arc, ds)
    return path.at(md)[1], np.diff(md)


def test_capstan_of_a_weightless_string_through_a_90_degree_build():
    t, ds = _build_tangents()
    n = len(ds)
    mu, T_bit, r = 0.3, 100e3, 0.0635
    zeros, ones = np.zeros(n), np.ones(n)
    up, _, _ = soft_string(t, ds, zeros, mu * ones, r * ones, "pick_up", bit_tension=T_bit)
    down, _, _ = soft_string(t, ds, zeros, mu * ones, r * ones, "slack_off", bit_tension=T_bit)
    assert up[0] == pytest.approx(T_bit * math.exp(mu * math.pi / 2), rel=2e-4)
    assert down[0] == pytest.approx(T_bit * math.exp(-mu * math.pi / 2), rel=2e-4)
    # converges to the capstan at first order in the element's dogleg
    t2, ds2 = _build_tangents(ds=0.25)
    m = len(ds2)
    up2, _, _ = soft_string(t2, ds2, np.zeros(m), mu * np.ones(m), r * np.ones(m), "pick_up", bit_tension=T_bit)
    exact = T_bit * math.exp(mu * math.pi / 2)
    assert abs(up2[0] - exact) < 0.3 * abs(up[0] - exact)
    # rotating: the tension stays T_bit, normal force T/R per length, torque mu T r * angle
    tension, normal, torque = soft_string(t, ds, zeros, mu * ones, r * ones, "rotating_off_bottom",
                                          bit_tension=T_bit)
    np.testing.assert_allclose(tension, T_bit, rtol=1e-14)
    np.testing.assert_allclose(normal, T_bit / (900.0 / (math.pi / 2)), rtol=1e-5)
    assert torque[0] == pytest.approx(mu * T_bit * r * math.pi / 2, rel=1e-5)


def test_normal_force_is_johancsiks_formula():
    # one element in 3-D: |T (t_lo - t_up) + w ds g_perp| against
    # sqrt((T dphi sin theta)^2 + (T dtheta + w ds sin theta)^2), dtheta = theta_top - theta_bottom
    th_up, th_lo, ph_up, ph_lo = math.radians(40.0), math.radians(40.3), math.radians(10.0), math.radians(10.4)
    t = np.array([[math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), math.cos(a)]
                  for a, p in ((th_up, ph_up), (th_lo, ph_lo))])
    T, w, ds = 200e3, 300.0, 10.0
    _, normal, _ = soft_string(t, np.array([ds]), np.array([w]), np.array([0.0]), np.array([0.0]), "static",
                               bit_tension=T)
    th = 0.5 * (th_up + th_lo)
    classic = math.hypot(T * (ph_lo - ph_up) * math.sin(th), T * (th_up - th_lo) + w * ds * math.sin(th))
    assert normal[0] * ds == pytest.approx(classic, rel=1e-4)


def test_well_a_torque_and_drag():
    p = DrillStringParams.from_toml(WELL_A)
    r = torque_drag(p)
    c, d = p.components
    w_c = c.linear_mass * G * c.buoyancy_factor
    w_d = d.linear_mass * G * d.buoyancy_factor
    # hanging: the buoyed weight times each component's vertical extent (TVD 2081.196 m at 2270 m MD)
    tvd_2270 = 1500.0 + 600.0 / (math.pi / 3) * math.sin(math.pi / 3) + 170.0 * 0.5
    assert r.hook_load("static") == pytest.approx(w_d * tvd_2270 + w_c * 115.0, rel=1e-6)
    assert r.hook_load("static") == pytest.approx(557.63e3, abs=10.0)
    assert r.hook_load("rotating_off_bottom") == r.hook_load("static")
    assert r.hook_load("pick_up") == pytest.approx(651.42e3, abs=50.0)
    assert r.hook_load("slack_off") == pytest.approx(491.73e3, abs=50.0)
    assert r.surface_torque("rotating_off_bottom") == pytest.approx(5.256e3, abs=5.0)
    for op in ("static", "pick_up", "slack_off"):
        assert r.surface_torque(op) == 0.0
    # in the 60-degree hold below the build the string lies on the low side: N = w sin(60)
    hold = (r.md[:-1] > 2110.0) & (r.md[:-1] < 2260.0)
    np.testing.assert_allclose(r.normal_force["pick_up"][hold], w_d * math.sin(math.pi / 3), rtol=1e-9)
    # nothing rubs in the vertical part (the casing included: no torque or drag above 1500 m)
    above = r.md <= 1500.0
    np.testing.assert_allclose(r.torque["rotating_off_bottom"][above], r.surface_torque("rotating_off_bottom"))
    # converged in the element length
    fine = torque_drag(p, element_length=0.25)
    for op in OPERATIONS:
        assert fine.hook_load(op) == pytest.approx(r.hook_load(op), rel=1e-4)
    assert fine.surface_torque("rotating_off_bottom") == pytest.approx(r.surface_torque("rotating_off_bottom"),
                                                                       rel=1e-3)


def test_torque_drag_needs_a_case():
    with pytest.raises(ValueError, match="no well case"):
        torque_drag(DrillStringParams())


def test_cli_writes_json_csv_png(tmp_path):
    out = tmp_path / "td"
    run = subprocess.run([sys.executable, "-m", "drillstring_stability", "torque-drag", "--params", str(WELL_A),
                          "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    data = json.loads((out / "torque_drag.json").read_text())
    for op in OPERATIONS:
        assert set(data[op]) == {"hook_load", "surface_torque"}
    assert data["pick_up"]["hook_load"] == pytest.approx(651.42e3, abs=50.0)
    assert data["rotating_off_bottom"]["surface_torque"] == pytest.approx(5.256e3, abs=5.0)
    assert data["case"]["well"]["bit_depth"] == 2500.0
    with open(out / "torque_drag.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2501 and float(rows[0]["md"]) == 0.0 and float(rows[-1]["md"]) == 2500.0
    assert float(rows[0]["tension_pick_up"]) == pytest.approx(data["pick_up"]["hook_load"], rel=1e-9)
    assert float(rows[0]["torque_rotating_off_bottom"]) == pytest.approx(
        data["rotating_off_bottom"]["surface_torque"], rel=1e-9)
    assert rows[-1]["component"] == "drill collars" and rows[0]["component"] == "drill pipe"
    assert {"normal_force_static", "normal_force_slack_off", "tension_slack_off"} <= set(rows[0])
    assert (out / "torque_drag.png").stat().st_size > 10_000


def test_cli_errors_are_one_line_with_exit_2(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "drillstring_stability", "torque-drag", *args,
                               "--out", str(tmp_path / "x")], capture_output=True, text=True)

    r = run()
    assert r.returncode == 2 and "needs a well case" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text(WELL_A.read_text().replace("hole_depth = 2505.0", "hole_depth = 2400.0")
                   .replace("inner_diameter = 0.0714375", "inner_diameter = 0.2"))
    r = run("--params", str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "well.bit_depth = 2500.0 m: the bit is deeper than the hole" in r.stderr
    assert "string.components[0].inner_diameter = 0.2 m: must be below" in r.stderr
    r = run("--params", str(WELL_A), "--set", "well.mud_density=9000")
    assert r.returncode == 2 and "well.mud_density = 9000" in r.stderr
