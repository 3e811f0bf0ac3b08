"""The well: its trajectory from survey stations and the wall friction (MODEL.md section 9).

Survey stations (measured depth md [m], inclination I [deg], azimuth A [deg]) are joined by
minimum-curvature arcs. Axes north, east, down (NED); the unit tangent of a station is
t = (sin I cos A, sin I sin A, cos I). Between stations i and i+1 (length L) the arc is the
circular arc in the plane of t_i and t_{i+1} through the dogleg beta = angle(t_i, t_{i+1}):
with u = t_i, n0 the unit normal (the part of t_{i+1} orthogonal to t_i), kappa = beta/L and
phi = kappa s at a distance s past station i::

    t(s) = cos(phi) u + sin(phi) n0
    r(s) = r_i + s [S(phi) u + sin(phi/2) S(phi/2) n0],     S(x) = sin(x)/x
    kappa n = kappa (-sin(phi) u + cos(phi) n0)     (zero on a straight part, beta = 0)

At s = L this is the classic step r_{i+1} - r_i = L/2 RF (t_i + t_{i+1}) with the ratio factor
RF = 2/beta tan(beta/2) (:func:`ratio_factor`, RF -> 1 as beta -> 0); written with S it has no
0/0 and no cancellation at small beta. Dogleg severity DLS = beta/L in deg/30 m.

Conventions: md from the surface; a value at a station belongs to the arc below it (the arc
[md_i, md_{i+1}) holds md_i; the last station closes the last arc). The azimuth of a vertical
tangent is taken as 0.

:class:`Well` adds the wall friction (static and dynamic coefficients, an optional Stribeck
decay speed) and :func:`well_from_dict` reads the ``[well]`` table of a string preset.
numpy only. SI units in, angles in radians out (inputs in degrees, as surveys are written).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ParameterError, check_finite

DEG = math.pi / 180.0
DLS_LENGTH = 30.0  # m: dogleg severity is stated in deg per 30 m
FRICTION_MAX = 1.0  # the largest friction coefficient accepted
MAX_DOGLEG = 179.0  # deg between two stations (a U-turn has no minimum-curvature arc)
WELL_KEYS = ("survey", "friction_static", "friction_dynamic", "stribeck_speed")
SURVEY_KIND = "a survey .csv file (a header line md, inc, azi; then md [m], inc [deg], " \
              "azi [deg] per line)"


def _sinc(x):
    """sin(x)/x, 1 at 0 (numpy's normalised sinc of x/pi)."""
    return np.sinc(np.asarray(x) / math.pi)


def ratio_factor(beta):
    """RF = 2/beta tan(beta/2) of the minimum-curvature method; 1 + beta^2/12 + beta^4/120
    below 1e-4 (no 0/0)."""
    b = np.asarray(beta, dtype=float)
    small = np.abs(b) < 1e-4
    safe = np.where(small, 1.0, b)
    return np.where(small, 1.0 + b * b / 12.0 + b**4 / 120.0, 2.0 / safe * np.tan(safe / 2.0))


def tangent(inc, azi) -> np.ndarray:
    """Unit tangent(s) (north, east, down) of inclination/azimuth [rad]; shape (..., 3)."""
    inc, azi = np.asarray(inc, dtype=float), np.asarray(azi, dtype=float)
    return np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], -1)


@dataclass(frozen=True)
class TrajectoryPoints:
    """The trajectory at measured depths ``md`` [m]: tvd, north, east [m], inclination,
    azimuth [rad], tangent t (..., 3) NED, curvature kappa [1/m], curvature_vector kappa n
    (..., 3) [1/m], dls [deg/30 m]. Arrays shaped like ``md`` (vectors with a last axis 3)."""

    md: np.ndarray
    tvd: np.ndarray
    north: np.ndarray
    east: np.ndarray
    inclination: np.ndarray
    azimuth: np.ndarray
    tangent: np.ndarray
    curvature: np.ndarray
    curvature_vector: np.ndarray
    dls: np.ndarray

    @property
    def position(self) -> np.ndarray:
        """(north, east, tvd) stacked on a last axis [m]."""
        return np.stack([self.north, self.east, self.tvd], -1)


def _station(i: int, md: float) -> str:
    return f"survey station {i + 1} (md {md:g} m)"


def check_survey(stations) -> np.ndarray:
    """The survey as an (n, 3) float array [md m, inc deg, azi deg in [0, 360)]; raises
    ParameterError naming the station (1-based, with its md) and the rule."""
    try:
        raw = [list(s) for s in stations]
    except TypeError:
        raise ParameterError("survey", stations, "a list of [md, inc, azi] stations "
                             "(m, deg, deg) or a .csv file name") from None
    if len(raw) < 2:
        raise ParameterError("survey", f"{len(raw)} station(s)", "at least 2 stations")
    out = np.empty((len(raw), 3))
    for i, row in enumerate(raw):
        if len(row) != 3:
            raise ParameterError(f"survey station {i + 1}", row, "[md, inc, azi] (3 numbers: "
                                 "m, deg, deg)")
        md = check_finite(f"survey station {i + 1} md", row[0])
        where = _station(i, md)
        inc = check_finite(f"{where} inclination", row[1])
        azi = check_finite(f"{where} azimuth", row[2])
        if i == 0 and md != 0.0:
            raise ParameterError(f"{where} md", md, "0 m (a survey starts at the surface)")
        if i > 0 and not md > out[i - 1, 0]:
            raise ParameterError(f"{where} md", md, f"> {out[i - 1, 0]:g} m, the md of station "
                                 f"{i} (md strictly increasing)")
        if not 0.0 <= inc <= 180.0:
            raise ParameterError(f"{where} inclination", inc, "in [0, 180] deg")
        out[i] = md, inc, azi % 360.0
    t = tangent(out[:, 1] * DEG, out[:, 2] * DEG)
    dot = np.einsum("ij,ij->i", t[:-1], t[1:])
    for i, c in enumerate(dot):
        if c < math.cos(MAX_DOGLEG * DEG):
            raise ParameterError(f"{_station(i + 1, out[i + 1, 0])} direction",
                                 f"{math.degrees(math.acos(max(-1.0, c))):.4g} deg from station "
                                 f"{i + 1}", f"a dogleg below {MAX_DOGLEG:g} deg between two "
                                 "stations (add stations along the turn)")
    return out


class Trajectory:
    """A well path through survey stations joined by minimum-curvature arcs (module doc).

    ``stations``: rows [md m, inclination deg, azimuth deg]; validated by
    :func:`check_survey`. :meth:`at` evaluates the path at any measured depths.
    """

    def __init__(self, stations):
        s = check_survey(stations)
        self.stations = s
        self.md = s[:, 0].copy()
        t = tangent(s[:, 1] * DEG, s[:, 2] * DEG)
        self.t = t
        u, v = t[:-1], t[1:]
        cross = np.linalg.norm(np.cross(u, v), axis=1)
        dot = np.einsum("ij,ij->i", u, v)
        self.beta = np.arctan2(cross, dot)  # dogleg per arc [rad]
        w = v - dot[:, None] * u
        wn = np.linalg.norm(w, axis=1)
        self.n0 = np.where(wn[:, None] > 0.0, w / np.where(wn > 0.0, wn, 1.0)[:, None], 0.0)
        self.seg_length = np.diff(self.md)
        self.kappa = self.beta / self.seg_length
        # station positions by the arc formula at s = L (continuous with :meth:`at`)
        r = np.zeros((len(self.md), 3))
        for i, L in enumerate(self.seg_length):
            b = self.beta[i]
            r[i + 1] = r[i] + L * (_sinc(b) * u[i] + math.sin(b / 2) * _sinc(b / 2) * self.n0[i])
        self.r = r  # (north, east, down) [m]

    @classmethod
    def vertical(cls, length: float) -> Trajectory:
        """A vertical well from the surface to ``length`` [m] (> 0)."""
        L = check_finite("length", length)
        if L <= 0.0:
            raise ParameterError("length", length, "> 0 m")
        return cls([[0.0, 0.0, 0.0], [L, 0.0, 0.0]])

    @property
    def length(self) -> float:
        """md of the last station [m]."""
        return float(self.md[-1])

    @property
    def dls_stations(self) -> np.ndarray:
        """Dogleg severity of each arc [deg/30 m] (n - 1 values)."""
        return self.kappa * DLS_LENGTH / DEG

    def segment(self, md) -> np.ndarray:
        """Index of the arc holding each md (arc i holds [md_i, md_{i+1}); the last closed)."""
        m = np.asarray(md, dtype=float)
        bad = ~np.isfinite(m) | (m < 0.0) | (m > self.length)
        if np.any(bad):
            v = m[bad].flat[0] if m.ndim else float(m)
            raise ParameterError("md", float(v), f"in [0, {self.length:g}] m (the survey)")
        return np.clip(np.searchsorted(self.md, m, side="right") - 1, 0, len(self.md) - 2)

    def at(self, md, arc=None) -> TrajectoryPoints:
        """The trajectory at measured depths ``md`` [m] (any shape; in [0, length]).

        ``arc``: optional arc indices (shaped like md) to evaluate on instead of the arc
        holding each md (the end of an arc seen from inside it: its own curvature).
        """
        m = np.asarray(md, dtype=float)
        i = self.segment(m) if arc is None else np.asarray(arc, dtype=np.intp)
        s = m - self.md[i]
        k = self.kappa[i]
        phi = k * s
        u, n0 = self.t[i], self.n0[i]
        c, sn = np.cos(phi)[..., None], np.sin(phi)[..., None]
        t = c * u + sn * n0
        pos = self.r[i] + s[..., None] * (_sinc(phi)[..., None] * u
                                          + (np.sin(phi / 2) * _sinc(phi / 2))[..., None] * n0)
        kn = k[..., None] * (-sn * u + c * n0)
        inc = np.arctan2(np.hypot(t[..., 0], t[..., 1]), t[..., 2])
        azi = np.mod(np.arctan2(t[..., 1], t[..., 0]), 2 * math.pi)
        return TrajectoryPoints(m, pos[..., 2], pos[..., 0], pos[..., 1], inc, azi, t, k, kn,
                                k * DLS_LENGTH / DEG)

    def dogleg_severity(self, md) -> np.ndarray:
        """DLS [deg/30 m] of the arc holding each md."""
        return self.kappa[self.segment(md)] * DLS_LENGTH / DEG

    def __eq__(self, other) -> bool:  # by value: two loads of one survey are equal
        return isinstance(other, Trajectory) and np.array_equal(self.stations, other.stations)

    def __hash__(self) -> int:
        return hash(self.stations.tobytes())

    def __repr__(self) -> str:
        return f"Trajectory({len(self.md)} stations to md {self.length:g} m)"


@dataclass(frozen=True)
class Well:
    """A well: its trajectory and the wall friction of the string against it.

    ``friction_static``, ``friction_dynamic`` in [0, 1] with dynamic <= static (Coulomb
    coefficients of the pipe on the wall); ``stribeck_speed`` [m/s] > 0 the decay speed from
    static to dynamic, or None: a plain step from static to dynamic at the slip.
    """

    trajectory: Trajectory
    friction_static: float = 0.0
    friction_dynamic: float = 0.0
    stribeck_speed: float | None = None

    def __post_init__(self):
        if not isinstance(self.trajectory, Trajectory):
            raise ParameterError("trajectory", type(self.trajectory).__name__, "a Trajectory")
        fs = check_finite("friction_static", self.friction_static)
        if not 0.0 <= fs <= FRICTION_MAX:
            raise ParameterError("friction_static", fs, f"in [0, {FRICTION_MAX:g}]")
        fd = check_finite("friction_dynamic", self.friction_dynamic)
        if not 0.0 <= fd <= fs:
            raise ParameterError("friction_dynamic", fd, f"in [0, friction_static = {fs:g}]")
        object.__setattr__(self, "friction_static", fs)
        object.__setattr__(self, "friction_dynamic", fd)
        if self.stribeck_speed is not None:
            vs = check_finite("stribeck_speed", self.stribeck_speed)
            if not 0.0 < vs <= 100.0:
                raise ParameterError("stribeck_speed", vs, "in (0, 100] m/s, or absent (a "
                                     "plain static/dynamic step)")
            object.__setattr__(self, "stribeck_speed", vs)

    @property
    def length(self) -> float:
        return self.trajectory.length

    @property
    def frictionless(self) -> bool:
        return self.friction_static == 0.0


def vertical_well(length: float) -> Well:
    """A vertical well of ``length`` [m] with no wall friction (the default of a preset)."""
    return Well(Trajectory.vertical(length))


def read_survey_csv(path: Path) -> np.ndarray:
    """Stations from a csv file (a header line naming md, inc, azi; then one station a line;
    blank lines and lines starting with # skipped). Any problem: FileFormatError naming the
    file and the line."""
    from ..errors import check_input_file

    check_input_file(path, SURVEY_KIND)
    rows, lines = [], []
    try:
        with open(path, newline="") as f:
            header = None
            for ln, rec in enumerate(csv.reader(f), start=1):
                if not rec or not "".join(rec).strip() or rec[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = [c.strip().lower() for c in rec]
                    if len(header) != 3 or not all(h.startswith(p) for h, p in
                                                   zip(header, ("md", "inc", "azi"),
                                                       strict=True)):
                        raise FileFormatError(path, f"line {ln}: header {rec!r} must name "
                                              "the columns md, inc, azi", SURVEY_KIND)
                    continue
                if len(rec) != 3:
                    raise FileFormatError(path, f"line {ln}: {len(rec)} fields, expected 3 "
                                          "(md, inc, azi)", SURVEY_KIND)
                try:
                    rows.append([float(x) for x in rec])
                except ValueError:
                    raise FileFormatError(path, f"line {ln}: {','.join(rec)!r} is not three "
                                          "numbers", SURVEY_KIND) from None
                lines.append(ln)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise FileFormatError(path, f"cannot be read ({type(exc).__name__}: {exc})",
                              SURVEY_KIND) from None
    if header is None:
        raise FileFormatError(path, "no header line md, inc, azi", SURVEY_KIND)
    try:
        return check_survey(rows)
    except ParameterError as exc:
        ln = _line_of(str(exc), lines)
        where = f"line {ln}: " if ln else ""
        raise FileFormatError(path, f"{where}{exc}", SURVEY_KIND) from None


def _line_of(message: str, lines: list[int]) -> int | None:
    """The file line of the station a check_survey message names (``survey station K``)."""
    import re

    m = re.search(r"survey station (\d+)", message)
    if not m or not lines:
        return None
    k = int(m.group(1))
    return lines[k - 1] if 1 <= k <= len(lines) else None


def well_from_dict(table: dict, base_dir: Path | str, name: str = "") -> Well:
    """The :class:`Well` of the ``[well]`` table of a string preset: ``survey`` (required) a
    list of [md, inc, azi] or the name of a csv file relative to ``base_dir`` (the preset's
    folder); ``friction_static``, ``friction_dynamic`` (default 0; dynamic defaults to
    static), ``stribeck_speed`` [m/s] (optional). Unknown keys raise naming the allowed ones."""
    where = f"string preset {name} [well]" if name else "[well]"
    if not isinstance(table, dict):
        raise ParameterError(where, table, "a table")
    unknown = sorted(set(table) - set(WELL_KEYS))
    if unknown:
        raise ParameterError(where, unknown, "keys among " + ", ".join(WELL_KEYS))
    if "survey" not in table:
        raise ParameterError(f"{where} survey", "missing", "a list of [md, inc, azi] stations "
                             "(m, deg, deg) or a .csv file name")
    survey = table["survey"]
    if isinstance(survey, str):
        stations = read_survey_csv(Path(base_dir) / survey)
    else:
        stations = survey
    fs = table.get("friction_static", 0.0)
    fd = table.get("friction_dynamic", fs)
    return Well(Trajectory(stations), fs, fd, table.get("stribeck_speed"))


__all__ = ["Trajectory", "TrajectoryPoints", "Well", "well_from_dict", "vertical_well",
           "read_survey_csv", "check_survey", "ratio_factor", "tangent", "DLS_LENGTH",
           "WELL_KEYS"]
