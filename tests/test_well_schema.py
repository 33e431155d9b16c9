"""The well case schema (issue 13.1): [well] and [[string.components]], validation collecting
every problem at once, the TOML round trip, minimum curvature, and the paper's default unchanged."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring import DrillStringParams, ParameterError
from drillstring.well import WELL_FIELDS, Well
from drillstring.wellpath import minimum_curvature, well_path

ROOT = Path(__file__).resolve().parents[1]
WELL_A = ROOT / "examples" / "cases" / "well_a.toml"

WELL = {"survey": [[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [2000.0, 30.0, 45.0]], "bit_depth": 1500.0,
        "hole_depth": 1600.0, "casing_shoe_depth": 500.0, "hole_diameter": 0.2159, "mud_density": 1100.0}
STRING = {"components": [{"name": "collars", "length": 100.0, "outer_diameter": 0.165, "inner_diameter": 0.0714},
                         {"name": "pipe", "outer_diameter": 0.127, "inner_diameter": 0.1086}]}


def case(well=None, string=None, **values):
    return DrillStringParams(values, well=WELL if well is None else well, string=STRING if string is None else string)


def problems_of(**kw) -> list[str]:
    with pytest.raises(ParameterError) as err:
        case(**kw)
    return err.value.problems


def test_the_default_is_the_papers_string_unchanged(tmp_path):
    p = DrillStringParams()
    assert p.well is None and p.string is None and p.components == () and p.case_tables() == {}
    text = p.to_toml()
    assert "[well]" not in text and "string.components" not in text
    (tmp_path / "d.toml").write_text(text)
    q = DrillStringParams.from_toml(tmp_path / "d.toml")
    assert q == p and hash(q) == hash(p) and q.to_toml() == text and repr(q) == "DrillStringParams()"
    assert set(p.to_dict()) == set(DrillStringParams.from_toml(WELL_A).to_dict())   # no new SCHEMA fields


def test_every_case_field_is_declared_with_unit_range_and_provenance():
    assert {"well.survey", "well.casing_shoe_depth", "well.hole_diameter", "well.cased_friction_static",
            "well.cased_friction_kinetic", "well.open_friction_static", "well.open_friction_kinetic",
            "well.mud_density", "well.bit_depth", "well.hole_depth", "well.survey.md",
            "well.survey.inclination", "well.survey.azimuth", "string.components.name",
            "string.components.length", "string.components.outer_diameter",
            "string.components.inner_diameter", "string.components.linear_mass",
            "string.components.contact_diameter", "string.components.youngs_modulus",
            "string.components.shear_modulus", "string.components.density"} == set(WELL_FIELDS)
    for path, f in WELL_FIELDS.items():
        assert f.description and f.provenance, path
        assert f.unit or f.kind is str or path.endswith("friction_static") or "friction" in path, path
    assert WELL_FIELDS["well.survey.inclination"].range_text() == "a finite number in [0, 180]"


def test_well_a_loads_with_its_numbers():
    p = DrillStringParams.from_toml(WELL_A)
    w = p.well
    assert [(s.md, s.inclination, s.azimuth) for s in w.survey] == [(0, 0, 0), (1500, 0, 0), (2100, 60, 0),
                                                                    (3000, 60, 0)]
    assert (w.casing_shoe_depth, w.hole_diameter, w.bit_depth, w.hole_depth, w.mud_density) == (
        1000.0, 0.2159, 2500.0, 2505.0, 1200.0)
    assert (w.cased_friction_static, w.cased_friction_kinetic) == (0.40, 0.22)
    assert (w.open_friction_static, w.open_friction_kinetic) == (0.45, 0.25)
    assert w.friction(999.0) == 0.22 and w.friction(1001.0) == 0.25 and w.friction(1001.0, kinetic=False) == 0.45
    collars, pipe = p.components
    assert (collars.name, collars.length, collars.md_bottom, collars.md_top) == ("drill collars", 230.0, 2500.0, 2270.0)
    assert (pipe.name, pipe.length, pipe.md_top) == ("drill pipe", 2270.0, 0.0)   # stretched to the surface
    assert collars.outer_diameter == pytest.approx(5.75 * 0.0254) and collars.inner_diameter == pytest.approx(
        2.8125 * 0.0254)
    assert pipe.outer_diameter == pytest.approx(5 * 0.0254) and pipe.inner_diameter == pytest.approx(4.276 * 0.0254)
    for c in p.components:   # the steel of [material], declared once
        assert (c.youngs_modulus, c.shear_modulus, c.density) == (207e9, 79.3e9, 7850.0)
        assert c.buoyancy_factor == pytest.approx(1 - 1200 / 7850)
        assert c.linear_mass == pytest.approx(7850 * math.pi / 4 * (c.outer_diameter ** 2 - c.inner_diameter ** 2))
        assert c.contact_radius == c.outer_diameter / 2
    assert pipe.linear_mass == pytest.approx(26.7132, abs=1e-4) and collars.linear_mass == pytest.approx(100.047, abs=1e-3)
    assert p.top_drive.inertia == 2000.0
    # the paper's bit and mud laws
    d = DrillStringParams()
    for k in ("bit.radius", "rock.contact_stress", "friction.mu_static", "mud.k_f", "mud.n_f", "mud.tau_y"):
        assert p[k] == d[k]


def test_round_trip_both_survey_forms_and_replace(tmp_path):
    p = DrillStringParams.from_toml(WELL_A)
    p.to_toml(tmp_path / "a.toml")
    q = DrillStringParams.from_toml(tmp_path / "a.toml")
    assert q == p and hash(q) == hash(p) and q.components == p.components
    tables = WELL_A.read_text().replace(
        "survey = [[0.0, 0.0, 0.0], [1500.0, 0.0, 0.0], [2100.0, 60.0, 0.0], [3000.0, 60.0, 0.0]]", "")
    tables += "".join(f"\n[[well.survey]]\nmd = {m}\ninclination = {i}\nazimuth = 0\n"
                      for m, i in [(0, 0), (1500, 0), (2100, 60), (3000, 60)])
    (tmp_path / "b.toml").write_text(tables)
    assert DrillStringParams.from_toml(tmp_path / "b.toml") == p
    r = p.replace(**{"well.mud_density": 1300, "mud.k_f": 3.0})
    assert r.well.mud_density == 1300.0 and r.mud.k_f == 3.0 and r.components[0].buoyancy_factor == pytest.approx(
        1 - 1300 / 7850)
    s = p.replace(**{"well.bit_depth": 2400.0})
    assert s.components[1].length == 2170.0        # the top component follows the bit
    assert p.replace(**{"operating.omega": 10.0}).well == p.well
    assert DrillStringParams(well=p.well, string=p.string, **{"material.density": 7850.0, "material.youngs_modulus":
                                                              207e9, "material.shear_modulus": 79.3e9,
                                                              "top_drive.inertia": 2000.0,
                                                              "modes.frequency_cutoff": 3.0}) == p


def test_every_problem_named_at_once():
    bad_well = {"survey": [[0.0, 0.0, 0.0], [1000.0, 190.0, 0.0], [900.0, 10.0, 360.0], [2000.0, 10.0]],
                "bit_depth": 1500.0, "hole_depth": 1400.0, "open_friction_kinetic": 0.5,
                "open_friction_static": 0.4, "mud_densty": 1200.0}
    bad_string = {"components": [{"name": "collars", "length": 100.0, "outer_diameter": 0.165,
                                  "inner_diameter": 0.17},
                                 {"name": "hwdp", "outer_diameter": 0.127, "inner_diameter": 0.07},
                                 {"name": "pipe", "length": -5.0, "outer_diameter": 0.127, "inner_diameter": 0.1}]}
    problems = problems_of(well=bad_well, string=bad_string, **{"mud.k_f": -1.0})
    text = "\n".join(problems)
    expected = [
        "mud.k_f = -1.0 Pa.s^n",                                                  # the schema's own, too
        "well.survey[1].inclination = 190.0 deg: allowed is a finite number in [0, 180] deg",
        "well.survey[2].azimuth = 360.0 deg: allowed is a finite number in [0, 360) deg",
        "well.survey[3] = [2000.0, 10.0]: must be [md m, inclination deg, azimuth deg] (3 numbers, got 2)",
        "well.mud_densty: unknown key (did you mean 'mud_density'?)",
        "well.bit_depth = 1500.0 m: the bit is deeper than the hole (well.hole_depth = 1400.0 m)",
        "well.open_friction_kinetic = 0.5: must not exceed well.open_friction_static = 0.4",
        "string.components[0].inner_diameter = 0.17 m: must be below string.components[0].outer_diameter = 0.165 m",
        "string.components[1].length: missing ('hwdp'); only the top component may omit it",
        "string.components[2].length = -5.0 m: allowed is a finite number in (0, inf) m",
    ]
    for e in expected:
        assert e in text, e
    assert len(problems) == len(expected), text


def test_survey_order_and_start():
    text = "\n".join(problems_of(well={**WELL, "survey": [[10.0, 0, 0], [1000.0, 0, 0], [1000.0, 5, 0],
                                                          [2000.0, 5, 0]]}))
    assert "well.survey[0].md = 10.0 m: the survey must start at the surface, md = 0 m" in text
    assert "well.survey[2].md = 1000.0 m: the survey must increase in depth (well.survey[1].md = 1000.0 m)" in text
    text = "\n".join(problems_of(well={**WELL, "hole_depth": 2500.0}))
    assert "well.hole_depth = 2500 m: deeper than the survey's last station (well.survey[2].md = 2000.0 m)" in text


def test_string_against_the_hole():
    long = {"components": [{"name": "collars", "length": 1700.0, "outer_diameter": 0.165, "inner_diameter": 0.07},
                           {"name": "pipe", "outer_diameter": 0.127, "inner_diameter": 0.1}]}
    text = "\n".join(problems_of(string=long))
    assert ("string.components: the components below the top one are 1700 m long: the string is longer than "
            "the hole (well.hole_depth = 1600 m)") in text
    no_room = {"components": [{**long["components"][0], "length": 1550.0}, long["components"][1]]}
    assert "nothing is left for the top component to reach the surface" in "\n".join(problems_of(string=no_room))
    given = {"components": [{**long["components"][0], "length": 100.0}, {**long["components"][1], "length": 1700.0}]}
    assert "the string is 1800 m long: longer than the hole (well.hole_depth = 1600 m)" in "\n".join(
        problems_of(string=given))
    short = {"components": [{**long["components"][0], "length": 100.0}, {**long["components"][1], "length": 1300.0}]}
    assert "the string is 1400 m long but reaches from the bit (well.bit_depth = 1500.0 m) to the surface" in \
        "\n".join(problems_of(string=short))
    exact = case(string={"components": [{**long["components"][0], "length": 100.0},
                                        {**long["components"][1], "length": 1400.0}]})
    assert exact.components[1].length == 1400.0
    fat = {"components": [{**long["components"][0], "length": 100.0, "outer_diameter": 0.22,
                           "contact_diameter": 0.23}, long["components"][1]]}
    text = "\n".join(problems_of(string=fat))
    assert "string.components[0].outer_diameter = 0.22 m ('collars'): must be below the hole diameter " \
           "well.hole_diameter = 0.2159 m" in text
    assert "string.components[0].contact_diameter = 0.23 m" in text
    text = "\n".join(problems_of(well={**WELL, "mud_density": 2000.0},
                                 string={"components": [{**STRING["components"][0], "density": 1900.0},
                                                        STRING["components"][1]]}))
    assert "well.mud_density = 2000.0 kg/m3: must be below the steel density of string.components[0] " \
           "('collars': string.components[0].density = 1900.0 kg/m3)" in text


def test_a_well_needs_its_string_and_tables_must_be_tables(tmp_path):
    with pytest.raises(ParameterError) as err:
        DrillStringParams(well=WELL)
    assert "[string]: missing" in str(err.value)
    with pytest.raises(ParameterError) as err:
        DrillStringParams(string=STRING)
    assert "[well]: missing" in str(err.value)
    (tmp_path / "x.toml").write_text("well = 3\n[string]\ncomponents = []\n")
    with pytest.raises(ParameterError) as err:
        DrillStringParams.from_toml(tmp_path / "x.toml")
    text = str(err.value)
    assert "[well]: must be a table (got 3)" in text and "string.components: missing" in text
    with pytest.raises(ParameterError) as err:
        case(well={k: v for k, v in WELL.items() if k not in ("survey", "bit_depth")})
    text = str(err.value)
    assert "well.survey: missing" in text and "well.bit_depth: missing" in text


def test_defaults_of_a_case():
    p = case(well={"survey": [[0, 0, 0], [2000, 0, 0]], "bit_depth": 1500.0})
    w = p.well
    assert w.hole_depth is None and w.bottom == 1500.0 and w.hole_diameter is None
    assert (w.casing_shoe_depth, w.mud_density) == (0.0, 1000.0)
    assert w.friction(10.0) == w.open_friction_kinetic          # no casing: open hole everywhere
    assert p.components[0].density == DrillStringParams().material.density


# --------------------------------------------------------------------------------------
# minimum curvature
# --------------------------------------------------------------------------------------
def test_minimum_curvature_of_well_a_against_hand_values():
    path = well_path(DrillStringParams.from_toml(WELL_A).well)
    R = 600.0 / (math.pi / 3)                        # build of 60 deg over 600 m: radius 572.958 m
    tvd_2100 = 1500.0 + R * math.sin(math.pi / 3)     # 1996.196 m
    dep_2100 = R * (1.0 - math.cos(math.pi / 3))      # 286.479 m
    assert tvd_2100 == pytest.approx(1996.196, abs=1e-3) and dep_2100 == pytest.approx(286.479, abs=1e-3)
    np.testing.assert_allclose(path.tvd, [0.0, 1500.0, tvd_2100, tvd_2100 + 900 * 0.5], rtol=0, atol=1e-9)
    np.testing.assert_allclose(path.horizontal_departure,
                               [0.0, 0.0, dep_2100, dep_2100 + 900 * math.sin(math.pi / 3)], rtol=0, atol=1e-9)
    assert path.horizontal_departure[3] == pytest.approx(1065.902, abs=1e-3)
    np.testing.assert_allclose(np.degrees(path.dogleg_severity) * 30.0, [0.0, 3.0, 0.0], atol=1e-12)  # 10/100 m
    pos, t = path.at([1800.0, 2500.0])                 # inside the arc, and the bit
    assert pos[0, 2] == pytest.approx(1500 + R * math.sin(math.radians(30)), abs=1e-9)
    assert pos[0, 0] == pytest.approx(R * (1 - math.cos(math.radians(30))), abs=1e-9)
    assert math.degrees(math.acos(t[0, 2])) == pytest.approx(30.0, abs=1e-9)
    assert pos[1, 2] == pytest.approx(2196.196, abs=1e-3) and pos[1, 0] == pytest.approx(632.889, abs=1e-3)


def test_minimum_curvature_of_a_horizontal_turn_and_a_3d_arc():
    # horizontal, turning from north to east over a quarter circle of 1000 m: radius 2000/pi
    path = minimum_curvature([0.0, 1000.0], [90.0, 90.0], [0.0, 90.0])
    R = 2000.0 / math.pi
    np.testing.assert_allclose(path.position[-1], [R, R, 0.0], atol=1e-9)
    # any arc: the chord between positions equals 2 R sin(beta/2), R = dMD/beta
    path = minimum_curvature([0.0, 300.0], [20.0, 70.0], [10.0, 130.0])
    beta = path.dogleg[0]
    t1, t2 = path.tangent
    assert math.cos(beta) == pytest.approx(float(t1 @ t2), abs=1e-12)
    chord = np.linalg.norm(path.position[1] - path.position[0])
    assert chord == pytest.approx(2 * 300.0 / beta * math.sin(beta / 2), rel=1e-12)
    mid, _ = path.at([150.0])                          # the arc's midpoint is equidistant from both ends
    assert np.linalg.norm(mid[0] - path.position[0]) == pytest.approx(np.linalg.norm(mid[0] - path.position[1]),
                                                                      rel=1e-12)
    assert isinstance(DrillStringParams.from_toml(WELL_A).well, Well)


def test_params_command_writes_the_case_back(tmp_path):
    out = tmp_path / "a.toml"
    run = subprocess.run([sys.executable, "-m", "drillstring_stability", "params", "--params", str(WELL_A),
                          "--set", "well.mud_density=1250", "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    q = DrillStringParams.from_toml(out)
    assert q == DrillStringParams.from_toml(WELL_A).replace(**{"well.mud_density": 1250.0})
    assert "[[string.components]]" in out.read_text()
