"""Sharp resonance peaks between grid points: the checker finds each member's own worst point.

Reference values are exact: the peak of a second-order pair ``wn²/(s² + 2ζ·wn·s + wn²)`` is
``1/(2ζ·sqrt(1 − ζ²))`` at ``ω = wn·sqrt(1 − 2ζ²)`` (and the dip of the same pair as zeros is
its inverse); closed loops are evaluated with python-control and their peak located with
scipy's bounded scalar minimizer, code the checker does not share.
"""

import dataclasses
import importlib
import os

import control
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import qftopt
from qftopt.spec.format import CheckSettings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOICE_COIL = os.path.join(ROOT, "specs", "voice_coil.yaml")
PPD = 200
"""The checker's default grid density (``check.points_per_decade``)."""


def between_grid_points(k: int) -> float:
    """The frequency midway (in log ω) between the dense grid points 10^(k/200) and 10^((k+1)/200)."""
    return 10.0 ** ((k + 0.5) / PPD)


def pair_peak(zeta: float) -> float:
    """|wn²/((jω)² + 2ζ·wn·jω + wn²)| at its peak, exact."""
    return 1.0 / (2.0 * zeta * np.sqrt(1.0 - zeta * zeta))


def dipole(zeta: float):
    """The dipole ``(s² + 2ζ·c·s + c²)/(c²·(s² + 2ζ·s + 1))``, ``c = 1 + 4ζ`` (a collocated mode:
    a lightly damped pole pair at 1 rad/s, its zero pair 4ζ above), as a python-control system."""
    s = control.tf("s")
    c = 1 + 4 * zeta
    return (s ** 2 + 2 * zeta * c * s + c ** 2) / (c ** 2 * (s ** 2 + 2 * zeta * s + 1))


def dipole_peak(zeta: float) -> tuple:
    """The dipole's largest gain and where (rad/s): python-control on a sweep 1e-3·ζ fine, refined
    by scipy's bounded minimizer."""
    sys = dipole(zeta)
    w = np.linspace(1 - 20 * zeta, 1 + 20 * zeta, 40001)
    mag = np.abs(sys(1j * w))
    i = int(np.argmax(mag))
    res = minimize_scalar(lambda x: -abs(sys(1j * x)), bounds=(w[i - 1], w[i + 1]), method="bounded",
                          options={"xatol": 1e-13})
    return -res.fun, res.x


def resonance_spec(zeta: float, kind: str, target_db: float, shape: str = "pair") -> tuple:
    """A family ``g·(wn/wn0)·H(s/wn)``, ``H`` a second-order pair (its inverse for ``lower``) or a
    :func:`dipole`, worst at the vertex ``g = 1, wn = wn0``, whose peak (dip) lies midway between
    two grid points; the bound puts the exact margin there at ``target_db``. Returns the spec and
    the peak's ω."""
    w_peak = between_grid_points(541)  # 509.3 rad/s, between 506.3 and 512.3
    if shape == "pair":
        height, where = pair_peak(zeta), np.sqrt(1.0 - 2.0 * zeta * zeta)
        h = f"wn**2/(s**2 + 2*{zeta!r}*wn*s + wn**2)"
        inverse = f"(s**2 + 2*{zeta!r}*wn*s + wn**2)/wn**2"
    else:
        height, where = dipole_peak(zeta)
        c = 1 + 4 * zeta
        h = f"(s**2 + 2*{zeta * c!r}*wn*s + {c * c!r}*wn**2)/({c * c!r}*(s**2 + 2*{zeta!r}*wn*s + wn**2))"
        inverse = None
    wn0 = float(w_peak / where)
    if kind == "upper":
        expr = f"Kc*g*(wn/{wn0!r})*{h}"
        bound = height * 10.0 ** (target_db / 20.0)
    else:
        expr = f"Kc*{inverse}/(g*(wn/{wn0!r}))"
        bound = 10.0 ** (-target_db / 20.0) / height
    spec = {
        "parameters": {"g": {"min": 0.5, "max": 1.0}, "wn": {"min": 0.9 * wn0, "max": wn0}},
        "tunables": {"Kc": {"min": 0.5, "max": 2}},
        "blocks": {"F": expr},
        "specs": [{"name": "peak", "kind": kind, "expr": "F", "bound": float(bound),
                   "omega": {"min": 10, "max": 10000}}],
        "objective": "Kc",
        "check": {"random_members": 200},
    }
    return spec, w_peak


ZETAS = [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 5e-2]


@pytest.mark.parametrize("search", [True, False])
@pytest.mark.parametrize("shape, kind", [("pair", "upper"), ("pair", "lower"), ("dipole", "upper")])
@pytest.mark.parametrize("zeta", ZETAS)
def test_a_sharp_peak_at_a_design_member_between_grid_points_is_found(zeta, shape, kind, search):
    # exact margin at the vertex: -0.3 dB by construction of the bound. Without the worst-case
    # search the sampled members alone must show it (a grid with a refinement of the envelope's
    # few lowest minima reads about +0.2 dB here for zeta <= 1e-3, from a random member).
    spec, w_peak = resonance_spec(zeta, kind, -0.3, shape)
    r = qftopt.check(spec, {"Kc": 1.0}, CheckSettings(random_members=200, worst_case_search=search))
    s = r.specs[0]
    assert not r.verified
    assert s.worst_margin_db == pytest.approx(-0.3, abs=0.01)
    assert s.omega == pytest.approx(w_peak, rel=max(zeta, 1e-4))
    assert s.member["g"] == 1.0 and s.member["origin"] == "vertex"


def spread_spec(zeta: float) -> tuple:
    """Two design members of ``wn²/(s² + 2ζ·wn·s + wn²)``: ``z`` is ``zeta`` (sharp, its peak
    between grid points) or 0.5 (smooth), as two scenarios; the allowed spread is 1.5 x the
    exact peak spread at the sharp peak's frequency, so the margin there is negative."""
    w_peak = between_grid_points(541)
    wn0 = float(w_peak / np.sqrt(1.0 - 2.0 * zeta * zeta))
    spec = {
        "parameters": {"wn": {"value": float(wn0)}},
        "scenarios": {"sharp": {"z": zeta}, "smooth": {"z": 0.5}},
        "tunables": {"Kc": {"min": 0.5, "max": 2}},
        "blocks": {"F": "Kc*wn**2/(s**2 + 2*z*wn*s + wn**2)", "TU": "2/(s/1000 + 1)", "TL": "1/(s/1000 + 1)"},
        "specs": [{"name": "spread", "kind": "spread", "expr": "F", "upper": "TU", "lower": "TL",
                   "omega": {"min": 10, "max": 10000}}],
        "objective": "Kc",
        "check": {"random_members": 0},
    }
    return spec, wn0


@pytest.mark.parametrize("zeta", [1e-4, 1e-3, 1e-2, 5e-2])
def test_a_spread_sees_one_members_sharp_peak(zeta):
    spec, wn0 = spread_spec(zeta)
    r = qftopt.check(spec, {"Kc": 1.0})
    # reference: the spread of the two members in dB, python-control, refined by scipy
    s = control.tf("s")
    sharp = wn0 ** 2 / (s ** 2 + 2 * zeta * wn0 * s + wn0 ** 2)
    smooth = wn0 ** 2 / (s ** 2 + 2 * 0.5 * wn0 * s + wn0 ** 2)

    def spread(w):
        return 20 * np.log10(abs(sharp(1j * w))) - 20 * np.log10(abs(smooth(1j * w)))

    w_peak = wn0 * np.sqrt(1 - 2 * zeta * zeta)
    res = minimize_scalar(lambda w: -spread(w), bounds=(w_peak * (1 - 4 * zeta), w_peak * (1 + 4 * zeta)),
                          method="bounded", options={"xatol": 1e-10 * w_peak})
    exact = 20 * np.log10(2.0) - spread(res.x)  # allowed spread |TU/TL| = 2 at every frequency
    assert r.specs[0].worst_margin_db == pytest.approx(exact, abs=0.01)
    assert r.specs[0].omega == pytest.approx(res.x, rel=max(zeta, 1e-4))


def voice_coil_peak(design: dict, member: dict) -> tuple:
    """``max|S(jω)|`` of one voice-coil member near its resonance and where (python-control,
    scipy's bounded minimizer about the peak of a 0.001 rad/s sweep)."""
    s = control.tf("s")
    d = design
    k, zr, wr = member["k"], member["zeta_r"], member["w_r"]
    P = k / s ** 2 * wr ** 2 / (s ** 2 + 2 * zr * wr * s + wr ** 2)
    lead = d["Lead_k"] * (s / d["Lead_z1"] + 1) * (s / d["Lead_z2"] + 1) / ((s / d["Lead_p1"] + 1) * (s / d["Lead_p2"] + 1))
    notch = ((s ** 2 / d["N_wn_zero1"] ** 2 + 2 * d["N_zeta_zero1"] * s / d["N_wn_zero1"] + 1)
             / (s ** 2 / d["N_wn_pole1"] ** 2 + 2 * d["N_zeta_pole1"] * s / d["N_wn_pole1"] + 1))
    S = control.feedback(1, lead * notch * P)
    w = np.arange(0.9 * wr, 1.05 * wr, 0.001)
    mag = np.abs(S(1j * w))
    i = int(np.argmax(mag))
    res = minimize_scalar(lambda x: -abs(S(1j * x)), bounds=(w[i - 1], w[i + 1]), method="bounded",
                          options={"xatol": 1e-9})
    return -res.fun, res.x


@pytest.fixture(scope="module")
def voice_coil():
    return qftopt.load_spec(VOICE_COIL)


def test_voice_coil_hand_design_fails_at_its_vertex_with_every_seed(voice_coil):
    design = dict(voice_coil.reference_designs["hand"], N_k=1.0)
    vertex = {"k": 1.3e6, "zeta_r": 0.01, "w_r": 5000.0}
    peak, w = voice_coil_peak(design, vertex)
    exact = 20 * np.log10(2.0) - 20 * np.log10(peak)
    assert exact == pytest.approx(-0.3018, abs=1e-4) and w == pytest.approx(4986.5, abs=0.1)
    for seed in range(4):
        r = qftopt.check(voice_coil, voice_coil.reference_designs["hand"],
                         dataclasses.replace(voice_coil.check, seed=seed))
        s = r.specs[0]
        assert not r.verified
        assert s.worst_margin_db == pytest.approx(exact, abs=0.01)
        assert s.omega == pytest.approx(w, rel=1e-4)
        assert {key: s.member[key] for key in vertex} == vertex


def test_without_the_samples_about_light_roots_the_peak_is_missed(voice_coil, monkeypatch):
    # The vertex's grid neighbours of its peak read about +2.2 dB while other members read
    # +0.15 dB elsewhere, so its grid minimum is not worth refining: only the samples about its
    # lightly damped roots show the peak. Without them (no root counts as light) the check
    # misses it, as a grid alone does.
    monkeypatch.setattr(importlib.import_module("qftopt.verify.peaks"), "LIGHT_SPACINGS", 0.0)
    blind = qftopt.check(voice_coil, voice_coil.reference_designs["hand"])
    assert blind.verified and blind.specs[0].worst_margin_db > 0.1


def face_spec(zeta: float) -> dict:
    """``g·(1 − 4((wn − wc)/wc)²)·wn²/(s² + 2ζ·wn·s + wn²)``: its peak is highest at ``g = 1`` (a
    face of the box) and ``wn = wc`` (inside), a member no sampling draws; the exact margin there
    is −0.3 dB."""
    wc = 500.0
    expr = f"Kc*g*(1 - 4*((wn - {wc!r})/{wc!r})**2)*wn**2/(s**2 + 2*{zeta!r}*wn*s + wn**2)"
    spec = {
        "parameters": {"g": {"min": 0.5, "max": 1.0}, "wn": {"min": 0.8 * wc, "max": 1.2 * wc, "nominal": 0.9 * wc}},
        "tunables": {"Kc": {"min": 0.5, "max": 2}},
        "blocks": {"F": expr},
        "specs": [{"name": "peak", "kind": "upper", "expr": "F", "bound": float(pair_peak(zeta) * 10 ** (-0.3 / 20)),
                   "omega": {"min": 10, "max": 10000}}],
        "objective": "Kc",
        "check": {"random_members": 100},
    }
    return spec


@pytest.mark.parametrize("zeta", [1e-3, 1e-2])
def test_the_worst_case_search_reaches_a_sharp_peak_on_a_face(zeta):
    spec = face_spec(zeta)
    sampled = qftopt.check(spec, {"Kc": 1.0}, CheckSettings(random_members=100, worst_case_search=False))
    assert sampled.specs[0].worst_margin_db > -0.3 + 0.02  # the sampled members fall short of it
    r = qftopt.check(spec, {"Kc": 1.0})
    s = r.specs[0]
    assert s.worst_margin_db == pytest.approx(-0.3, abs=0.01)
    assert s.member["g"] == 1.0 and s.member["wn"] == pytest.approx(500.0, rel=0.02)
    assert s.omega == pytest.approx(s.member["wn"] * np.sqrt(1 - 2 * zeta * zeta), rel=1e-6)  # its own peak


def test_the_members_own_points_do_not_depend_on_how_members_are_chunked(voice_coil, monkeypatch):
    # The grid's samples are kept against the final envelope, so the blocks the dense grid is
    # evaluated in (CHUNK_ELEMENTS) change nothing, bit for bit.
    check_module = importlib.import_module("qftopt.verify.check")
    settings = dataclasses.replace(voice_coil.check, random_members=100)
    whole = qftopt.check(voice_coil, voice_coil.reference_designs["hand"], settings)
    monkeypatch.setattr(check_module, "CHUNK_ELEMENTS", 1000)  # 1 member per chunk on 662 points
    chunked = qftopt.check(voice_coil, voice_coil.reference_designs["hand"], settings)
    assert chunked.members_checked == whole.members_checked
    for a, b in zip(whole.specs, chunked.specs):
        assert [(c.omega, c.margin_db, c.member) for c in a.critical] == \
            [(c.omega, c.margin_db, c.member) for c in b.critical]
