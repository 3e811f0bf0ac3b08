"""The well's trajectory (fmu_drill/physics/well.py): minimum curvature against exact cases,
dogleg severity, the survey's validation and the [well] table of a string preset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from fmu_drill.errors import FileFormatError, ParameterError
from fmu_drill.physics.string import load_string_preset
from fmu_drill.physics.well import (
    Trajectory,
    Well,
    ratio_factor,
    read_survey_csv,
    tangent,
    vertical_well,
    well_from_dict,
)

DEG = math.pi / 180


def _build(kop=500.0, rate=3.0, inc_end=90.0, azi=30.0, step=30.0):
    """Stations of a constant build of ``rate`` deg/30 m from ``kop`` to ``inc_end``."""
    n = int(round(inc_end / rate))
    st = [[0.0, 0.0, azi], [kop, 0.0, azi]]
    st += [[kop + k * step, k * rate, azi] for k in range(1, n + 1)]
    return st


def test_constant_build_lies_on_the_circle_to_1e_9_m():
    kop, rate, azi = 500.0, 3.0, 30.0
    traj = Trajectory(_build(kop, rate, 90.0, azi))
    R = 30.0 / (rate * DEG)  # radius of curvature [m]
    md = np.concatenate([np.linspace(kop, traj.length, 1237), [kop + 0.1, 1e-3 + kop]])
    p = traj.at(md)
    inc = (md - kop) / R
    h = R * (1 - np.cos(inc))
    np.testing.assert_allclose(p.tvd, kop + R * np.sin(inc), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.north, h * math.cos(azi * DEG), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.east, h * math.sin(azi * DEG), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.inclination, inc, rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.curvature, 1 / R, rtol=1e-12)
    np.testing.assert_allclose(p.dls, rate, rtol=1e-12)
    # the curvature vector points to the centre of the circle: -(sin I, cos I) rotated
    np.testing.assert_allclose(p.curvature_vector[:, 2], -np.sin(inc) / R, atol=1e-15)
    np.testing.assert_allclose(np.hypot(p.curvature_vector[:, 0], p.curvature_vector[:, 1]),
                               np.cos(inc) / R, atol=1e-15)
    # vertical part: straight, no curvature
    q = traj.at(np.linspace(0, kop - 1e-9, 50))
    np.testing.assert_array_equal(q.curvature_vector, 0.0)
    np.testing.assert_allclose(q.tvd, np.linspace(0, kop - 1e-9, 50), atol=1e-12)


def _textbook(stations):
    """The classic minimum-curvature positions: dr = dMD/2 RF (t_i + t_i+1), with the
    dogleg from the textbook cos formula."""
    s = np.asarray(stations, dtype=float)
    r = np.zeros((len(s), 3))
    for i in range(len(s) - 1):
        (m1, i1, a1), (m2, i2, a2) = s[i] * [1, DEG, DEG], s[i + 1] * [1, DEG, DEG]
        cb = math.cos(i2 - i1) - math.sin(i1) * math.sin(i2) * (1 - math.cos(a2 - a1))
        b = math.acos(min(1.0, cb))
        rf = 2 / b * math.tan(b / 2) if b > 1e-12 else 1.0
        t1, t2 = tangent(i1, a1), tangent(i2, a2)
        r[i + 1] = r[i] + (m2 - m1) / 2 * rf * (t1 + t2)
    return r


BUILD_TURN = [[0, 0, 0], [600, 0, 0], [900, 25, 40], [1200, 50, 75], [1500, 62, 110],
              [2200, 62, 110], [2500, 80, 150], [3100, 80, 150]]


def test_3d_build_and_turn_against_an_independent_construction():
    traj = Trajectory(BUILD_TURN)
    # stations: the textbook step (RF formula, textbook dogleg)
    np.testing.assert_allclose(traj.at(traj.md).position[:, [0, 1, 2]],
                               _textbook(BUILD_TURN)[:, [0, 1, 2]], rtol=0, atol=1e-9)
    # inside an arc: t_i rotated about t_i x t_i+1 (Rodrigues), positions by quadrature
    rng = np.random.default_rng(3)
    for i in (1, 2, 3, 5):
        (m1, i1, a1), (m2, i2, a2) = BUILD_TURN[i], BUILD_TURN[i + 1]
        u, v = tangent(i1 * DEG, a1 * DEG), tangent(i2 * DEG, a2 * DEG)
        axis = np.cross(u, v)
        beta = math.asin(np.linalg.norm(axis))
        beta = beta if u @ v >= 0 else math.pi - beta
        k = axis / np.linalg.norm(axis)

        def rot(s, u=u, k=k, beta=beta, L=m2 - m1):
            th = beta * s / L
            return u * math.cos(th) + np.cross(k, u) * math.sin(th) + k * (k @ u) * (
                1 - math.cos(th))

        r0 = traj.at(m1).position
        for s in rng.uniform(0, m2 - m1, 4):
            want = r0 + [quad(lambda x, j=j: rot(x)[j], 0, s, epsabs=1e-13)[0] for j in range(3)]
            p = traj.at(m1 + s)
            np.testing.assert_allclose(p.position, want, rtol=0, atol=1e-9)
            np.testing.assert_allclose(p.tangent, rot(s), atol=1e-13)
            # curvature vector = dt/ds (central difference of the independent rotation)
            dts = (rot(s + 1e-3) - rot(s - 1e-3)) / 2e-3
            np.testing.assert_allclose(p.curvature_vector, dts, atol=1e-9)
            assert p.curvature == pytest.approx(beta / (m2 - m1), rel=1e-12)


def test_dls_and_unit_tangent_and_the_textbook_dogleg():
    traj = Trajectory(BUILD_TURN)
    s = np.asarray(BUILD_TURN, dtype=float)
    for i in range(len(s) - 1):
        i1, a1, i2, a2 = s[i, 1] * DEG, s[i, 2] * DEG, s[i + 1, 1] * DEG, s[i + 1, 2] * DEG
        cb = math.cos(i2 - i1) - math.sin(i1) * math.sin(i2) * (1 - math.cos(a2 - a1))
        beta = math.acos(min(1.0, cb))
        assert traj.dls_stations[i] == pytest.approx(beta / DEG * 30 / (s[i + 1, 0] - s[i, 0]),
                                                     rel=1e-9, abs=1e-12)
    md = np.linspace(0, traj.length, 501)
    p = traj.at(md)
    np.testing.assert_allclose(np.linalg.norm(p.tangent, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", p.tangent, p.curvature_vector), 0.0,
                               atol=1e-17)
    np.testing.assert_allclose(p.dls, traj.dogleg_severity(md), rtol=0)
    assert traj.dogleg_severity(1000.0) == pytest.approx(traj.dls_stations[2], rel=1e-15)
    # md, inclination, azimuth at the stations come back
    q = traj.at(traj.md)
    np.testing.assert_allclose(q.inclination / DEG, s[:, 1], atol=1e-12)
    incl = s[:, 1] > 0
    np.testing.assert_allclose(q.azimuth[incl] / DEG, s[incl, 2], atol=1e-11)


def test_ratio_factor_small_doglegs_have_no_cancellation():
    for b in (1e-3, 1e-2, 0.5, 2.0):
        assert float(ratio_factor(b)) == pytest.approx(2 / b * math.tan(b / 2), rel=1e-15)
    for b in (0.0, 1e-12, 1e-8, 9.9e-5):
        assert float(ratio_factor(b)) == pytest.approx(1 + b * b / 12, rel=1e-15)
    # a dogleg of 1e-7 deg over 30 m: the arc's end is the straight step to round-off
    tr = Trajectory([[0, 0, 0], [100, 30, 10], [130, 30 + 1e-7, 10]])
    p = tr.at(130.0)
    straight = tr.at(100.0).position + 15 * (tangent(30 * DEG, 10 * DEG)
                                             + tangent((30 + 1e-7) * DEG, 10 * DEG))
    np.testing.assert_allclose(p.position, straight, rtol=0, atol=1e-12)
    assert p.curvature == pytest.approx(1e-7 * DEG / 30, rel=1e-6)


def test_vertical_and_length():
    tr = Trajectory.vertical(2500.0)
    assert tr.length == 2500.0
    p = tr.at([0.0, 1000.0, 2500.0])
    np.testing.assert_array_equal(p.tvd, [0.0, 1000.0, 2500.0])
    np.testing.assert_array_equal(p.curvature, 0.0)
    w = vertical_well(1200.0)
    assert w.length == 1200.0 and w.friction_static == 0.0 and w.frictionless
    with pytest.raises(ParameterError, match=r"^md = 2600.0 .* in \[0, 2500\] m"):
        tr.at([100.0, 2600.0])


@pytest.mark.parametrize("stations, match", [
    ([[10, 0, 0], [100, 0, 0]], r"^survey station 1 \(md 10 m\) md = 10.0 .* must be 0 m"),
    ([[0, 0, 0], [100, 5, 0], [100, 6, 0]],
     r"^survey station 3 \(md 100 m\) md = 100.0 .*> 100 m, the md of station 2 \(md strictly"),
    ([[0, 0, 0], [100, 5, 0], [90, 6, 0]], r"^survey station 3 \(md 90 m\) md = 90.0 "),
    ([[0, 0, 0], [100, 181, 0]],
     r"^survey station 2 \(md 100 m\) inclination = 181.0 .* in \[0, 180\] deg"),
    ([[0, 0, 0], [100, -1, 0]], r"^survey station 2 \(md 100 m\) inclination = -1.0 "),
    ([[0, 0, 0], [100, 5, float("nan")]], r"^survey station 2 \(md 100 m\) azimuth = nan "),
    ([[0, 0, 0], [float("inf"), 5, 0]], r"^survey station 2 md = inf "),
    ([[0, 0, 0]], r"^survey = '1 station\(s\)'.* at least 2 stations"),
    ([[0, 0, 0], [100, 5]], r"^survey station 2 = \[100, 5\] .*3 numbers"),
    ([[0, 0, 0], [100, 0, 0], [110, 180, 0]], r"^survey station 3 \(md 110 m\) direction"),
])
def test_survey_validation_names_the_station_and_the_rule(stations, match):
    with pytest.raises(ParameterError, match=match) as exc:
        Trajectory(stations)
    assert "\n" not in str(exc.value)


def test_azimuth_normalised_and_equality_by_value():
    tr = Trajectory([[0, 0, 0], [100, 10, -90], [200, 10, 450]])
    np.testing.assert_allclose(tr.stations[:, 2], [0, 270, 90])
    same = Trajectory([[0, 0, 0], [100, 10, 270], [200, 10, 90]])
    assert tr == same and hash(tr) == hash(same) and tr != Trajectory.vertical(200)
    assert load_string_preset("well-j-2500") == load_string_preset("well-j-2500")


@pytest.mark.parametrize("kw, match", [
    (dict(friction_static=-0.1), r"^friction_static = -0.1 .* in \[0, 1\]"),
    (dict(friction_static=1.5), r"^friction_static = 1.5 "),
    (dict(friction_static=0.2, friction_dynamic=0.3),
     r"^friction_dynamic = 0.3 .* in \[0, friction_static = 0.2\]"),
    (dict(friction_static=0.2, friction_dynamic=-0.01), r"^friction_dynamic = -0.01 "),
    (dict(friction_static=0.3, friction_dynamic=0.2, stribeck_speed=0.0),
     r"^stribeck_speed = 0.0 .* in \(0, 100\] m/s"),
])
def test_well_friction_validation_names_the_key(kw, match):
    with pytest.raises(ParameterError, match=match):
        Well(Trajectory.vertical(100.0), **kw)


def test_well_from_dict_inline_and_csv(tmp_path):
    w = well_from_dict({"survey": BUILD_TURN, "friction_static": 0.3, "friction_dynamic": 0.2,
                        "stribeck_speed": 0.05}, tmp_path, "x")
    assert (w.friction_static, w.friction_dynamic, w.stribeck_speed) == (0.3, 0.2, 0.05)
    f = tmp_path / "s.csv"
    f.write_text("md,inc,azi\n" + "".join(f"{m},{i},{a}\n" for m, i, a in BUILD_TURN)
                 + "\n# a comment\n")
    w2 = well_from_dict({"survey": "s.csv", "friction_static": 0.25}, tmp_path, "x")
    np.testing.assert_array_equal(w2.trajectory.stations, w.trajectory.stations)
    assert w2.friction_dynamic == 0.25  # dynamic defaults to static
    with pytest.raises(ParameterError, match=r"^string preset x \[well\] = \['frictions'\] .*"
                                             "keys among survey, friction_static"):
        well_from_dict({"survey": BUILD_TURN, "frictions": 1}, tmp_path, "x")
    with pytest.raises(ParameterError, match=r"^string preset x \[well\] survey = 'missing'"):
        well_from_dict({"friction_static": 0.1}, tmp_path, "x")


@pytest.mark.parametrize("text, match", [
    (None, r"s.csv: no such file"),
    ("", r"s.csv: .*empty file"),
    ("md,inc,azi\n0,0,0\n100,x,0\n", r"s.csv: line 3: '100,x,0' is not three numbers"),
    ("md,inc,azi\n0,0,0\n100,1\n", r"s.csv: line 3: 2 fields, expected 3"),
    ("depth,i,a\n0,0,0\n100,1,0\n", r"s.csv: line 1: header .* md, inc, azi"),
    ("md,inc,azi\n0,0,0\n\n100,1,0\n90,2,0\n",
     r"s.csv: line 5: survey station 3 \(md 90 m\) md = 90.0 .*strictly increasing"),
    ("md,inc,azi\n0,0,0\n100,200,0\n", r"s.csv: line 3: survey station 2 .* inclination"),
    ("md,inc,azi\n", r"s.csv: survey = '0 station\(s\)'"),
])
def test_bad_csv_names_the_file_and_the_line(tmp_path, text, match):
    f = tmp_path / "s.csv"
    if text is not None:
        f.write_text(text)
    with pytest.raises(FileFormatError, match=match) as exc:
        read_survey_csv(f)
    assert "\n" not in str(exc.value)


def _preset(tmp_path, well: str, src="well-3km") -> str:
    base = load_string_preset.__globals__["strings_dir"]() / f"{src}.toml"
    p = tmp_path / "p.toml"
    p.write_text(base.read_text() + "\n[well]\n" + well)
    return str(p)


def test_a_preset_without_a_well_is_vertical_and_frictionless():
    for name in ("well-2km", "well-3km", "well-5km"):
        p = load_string_preset(name)
        assert p.well.length == p.length and p.well.frictionless
        np.testing.assert_array_equal(p.well.trajectory.stations, [[0, 0, 0], [p.length, 0, 0]])


def test_preset_well_table_and_the_survey_reaching_the_string(tmp_path):
    p = load_string_preset(_preset(tmp_path, "survey = [[0, 0, 0], [1500, 0, 0], [3200, 40, 0]]\n"
                                              "friction_static = 0.3\nfriction_dynamic = 0.2\n"))
    assert p.well.length == 3200.0 and p.well.friction_dynamic == 0.2
    short = _preset(tmp_path, "survey = [[0, 0, 0], [2990, 10, 0]]\n")
    with pytest.raises(ParameterError, match=r"\[well\] survey \(md of its last station\) = "
                                             r"2990.0 .*>= 3000 m, the string's length"):
        load_string_preset(short)
