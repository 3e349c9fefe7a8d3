"""The paper's model as posed in specs/paper.yaml, against hand derivations from Table I."""

import numpy as np
import pytest

from qftopt.expressions import expr as ex
from qftopt.spec import members
from qftopt.evaluate.response import frequency_response, transfer_functions


def test_design_members_are_vertices_times_scenarios_plus_nominal(paper_spec):
    fam = members.design_members(paper_spec)
    assert len(fam) == 2**4 * 2 + 1  # 4 independent uncertain parameters, 2 operating points, nominal
    assert fam.origin[0] == "nominal" and fam.scenario[0] == "centred"
    np.testing.assert_allclose(fam.values["V1o"] + fam.values["V2o"], 5.28e-4, rtol=1e-12)


def test_nominal_velocity_constant(paper_spec):
    # docs/paper.md / derivation: lim s*G(s) = R*T*kv*Cf/(alpha*A*P) = 287*300*0.25e-3*13.6/(0.9*10.6e-4*3.7e5)
    expected = 287 * 300 * 0.25e-3 * 13.6 / (0.9 * 10.6e-4 * 3.7e5)
    assert expected == pytest.approx(0.829, abs=5e-4)
    nom = members.nominal(paper_spec)
    w = np.array([1e-5])
    g = frequency_response(paper_spec, nom, paper_spec.reference_designs["hand"], {"G": ex.parse("G1*G2")}, w)["G"]
    assert abs(1j * w[0] * g[0, 0]) == pytest.approx(expected, rel=1e-6)


def test_nominal_pneumatic_resonance(paper_spec):
    # docs/paper.md: the pneumatic spring gives wn = 45.58 rad/s, zeta = 0.402 (paper: peaking near 45 rad/s).
    # Derivation: M V1 V2 s^2 + b V1 V2 s + alpha*gamma*A^2*P*(V1+V2) = 0 with V1 = V2 = 2.64e-4.
    nom = members.nominal(paper_spec)
    tf = transfer_functions(paper_spec, nom, paper_spec.reference_designs["hand"], {"G2": ex.Name("G2")})["G2"]
    _, _, poles = tf.member(0)
    pair = poles[np.abs(poles.imag) > 1]
    wn = np.abs(pair[0])
    zeta = -pair[0].real / wn
    assert wn == pytest.approx(45.6, abs=0.05)
    assert zeta == pytest.approx(0.40, abs=0.005)


def test_closed_loop_order_and_no_spurious_pole_at_zero(paper_spec):
    # Centred (Cp = 0): G = c/(s (tau_v s + 1) quad(s)) is 4th order; PI adds 1, the high-pass 1:
    # T has 6 poles. The s factors of G1's and G2's (gamma R T Cp + V s) terms must cancel.
    nom = members.nominal(paper_spec)
    hand = paper_spec.reference_designs["hand"]
    tf = transfer_functions(paper_spec, nom, hand, {"T": ex.Name("T")})["T"]
    k, zeros, poles = tf.member(0)
    assert len(poles) == 6
    assert np.all(poles.real < -1.0)
    # The paper: K_PL = 0.5e-5 damps the dominant pair at 0.87 and the far pair at 0.47 (Sec. III-B);
    # the paper's figures use tau_v -> 0, we keep tau_v = 4.2 ms, so compare at 0.02.
    complex_poles = poles[poles.imag > 1e-6]
    zetas = sorted(-p.real / abs(p) for p in complex_poles)
    assert zetas[0] == pytest.approx(0.47, abs=0.02)
    assert zetas[1] == pytest.approx(0.87, abs=0.02)


def test_zpk_agrees_with_direct_evaluation_for_all_members(paper_spec):
    fam = members.concat([members.design_members(paper_spec), members.random_members(paper_spec, 50, 1)])
    hand = paper_spec.reference_designs["hand"]
    nodes = {"T": ex.Name("T"), "TD": ex.Name("TD")}
    w = np.logspace(-1, 3, 41)
    direct = frequency_response(paper_spec, fam, hand, nodes, w)
    exact = transfer_functions(paper_spec, fam, hand, nodes)
    for key in nodes:
        np.testing.assert_allclose(exact[key](1j * w), direct[key], rtol=1e-9)
