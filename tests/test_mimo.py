"""Multivariable loops: the spec form, the exact closed-loop elements and characteristic
polynomial against python-control's state-space interconnection, the Nyquist count on
det(I + PG), bad input, and a 2 × 2 solve.

Every reference value comes from python-control (``control.feedback`` of state-space systems
built here, independently of qftopt's algebra): the closed-loop frequency responses at chosen
frequencies, and the eigenvalues of the closed loop's state matrix.
"""

import copy
import subprocess
import sys

import control
import numpy as np
import pytest
import yaml

import qftopt
from qftopt.errors import SpecError
from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem

# The multivariable form of docs/spec.md as written (its `prefilter: ...` line is a placeholder
# and is left out), with the parameters it names.
DOCUMENTED_FORM = """
plant:                       # n x n (n <= 4), each entry an expression in s and parameters,
  - [k1/(s + a), c12/(s + b)]   # a measured block or a python-control object
  - [c21/(s + a), k2/(s + b)]
controller:
  diagonal:                  # or `matrix:` with structures or 0 per entry
    - {name: G1, structure: pi, kp: {min: 0, max: 100}, ki: {min: 0, max: 100}}
    - {name: G2, structure: pi, kp: {min: 0, max: 100}, ki: {min: 0, max: 100}}
specs:
  - {name: rs1, kind: upper, expr: "S[1,1]", bound: 1.6, omega: {min: 0.01, max: 100}}
  - {name: c12, kind: upper, expr: "T[1,2]", bound: 0.3, omega: {min: 0.01, max: 100}}
objective: G1_kp + G2_kp
"""

DOCUMENTED_PARAMETERS = {"k1": {"min": 1, "max": 2}, "k2": {"min": 1, "max": 2}, "a": {"min": 1, "max": 2},
                    "b": {"min": 2, "max": 3}, "c12": 0.3, "c21": 0.2}


def documented_spec(**changes):
    data = yaml.safe_load(DOCUMENTED_FORM)
    data["parameters"] = copy.deepcopy(DOCUMENTED_PARAMETERS)
    data.update(changes)
    return data


def error_of(data) -> SpecError:
    with pytest.raises(SpecError) as info:
        qftopt.load_spec(data)
    return info.value


# ------------------------------------------------------------------------- python-control models


def stacked(entries) -> control.StateSpace:
    """An n × m state-space system from SISO entries (``None`` for 0), each realized on its own
    (python-control's SISO ``tf2ss``) and stacked: the transfer matrix is exact, the
    realization not minimal where entries share poles."""
    rows, cols = len(entries), len(entries[0])
    parts = [(i, j, control.tf2ss(e)) for i, row in enumerate(entries) for j, e in enumerate(row) if e is not None]
    nx = sum(p.nstates for _, _, p in parts)
    A, B, C, D = np.zeros((nx, nx)), np.zeros((nx, cols)), np.zeros((rows, nx)), np.zeros((rows, cols))
    k = 0
    for i, j, p in parts:
        sl = slice(k, k + p.nstates)
        A[sl, sl], B[sl, j], C[i, sl] = p.A, p.B[:, 0], p.C[0]
        D[i, j] += p.D[0, 0]
        k += p.nstates
    return control.ss(A, B, C, D)


def response(sys: control.StateSpace, omega) -> np.ndarray:
    """Frequency response, shape (outputs, inputs, frequencies)."""
    return np.asarray(sys(1j * np.asarray(omega)))


def closed_loop_elements(P: control.StateSpace, G: control.StateSpace, F=None) -> dict:
    """python-control's closed loop of ``y = P u``, ``u = G (F r − y)``."""
    n = P.noutputs
    eye = control.ss([], [], [], np.eye(n))
    out = {"S": control.feedback(eye, P * G), "SP": control.feedback(P, G), "GS": control.feedback(G, P)}
    T = control.feedback(P * G, eye)
    out["T"] = T * F if F is not None else T
    return out


def qftopt_elements(spec, family, design, omega, names) -> dict:
    nodes = {name: ex.Name(spec.mimo.element(name)) for name in names}
    return frequency_response(spec, family, design, nodes, omega)


# ------------------------------------------------------------------------- the spec form


def test_the_documented_form_loads_with_elements_as_blocks():
    spec = qftopt.load_spec(documented_spec())
    loop = spec.mimo
    assert loop.size == 2 and loop.diagonal and loop.rational
    assert loop.controller == (("G1", None), (None, "G2"))
    assert [item.expr_name for item in spec.specs] == ["S_1_1", "T_1_2"]
    assert set(spec.tunables) == {"G1_kp", "G1_ki", "G2_kp", "G2_ki"}
    assert list(spec.stability_functions()) == ["characteristic"]


def test_a_single_loop_keeps_the_specs_expressions_as_its_stability_functions(paper_spec):
    assert paper_spec.mimo is None
    assert paper_spec.stability_functions() == {it.expr_name: it.expr for it in paper_spec.specs}


def documented_member_systems(spec, family, i, design):
    v = {k: float(family.values[k][i]) for k in ("k1", "k2", "a", "b", "c12", "c21")}
    # minimal: P = K·diag(1/(s + a), 1/(s + b)), McMillan degree 2
    P = control.ss(np.diag([-v["a"], -v["b"]]), np.eye(2), [[v["k1"], v["c12"]], [v["c21"], v["k2"]]], np.zeros((2, 2)))
    G = stacked([[control.tf([design["G1_kp"], design["G1_ki"]], [1, 0]), None],
                 [None, control.tf([design["G2_kp"], design["G2_ki"]], [1, 0])]])
    return P, G


def test_2x2_elements_equal_python_control_feedback_on_random_members():
    spec = qftopt.load_spec(documented_spec(specs=[
        {"name": n, "kind": "upper", "expr": e, "bound": 100, "omega": {"min": 0.01, "max": 100}}
        for n, e in [("a", "S[1,2]"), ("b", "T[2,1]"), ("c", "SP[1,1]"), ("d", "GS[2,1]"), ("e", "L[1]"),
                     ("f", "S[2,2]"), ("g", "T[1,1]"), ("h", "SP[2,1]"), ("i", "GS[1,2]")]]))
    family = mem.random_members(spec, 6, seed=11)
    rng = np.random.default_rng(4)
    omega = np.array([0.013, 0.31, 1.7, 9.0, 64.0])
    names = [f"{k}[{i},{j}]" for k in ("S", "T", "SP", "GS") for i in (1, 2) for j in (1, 2)]
    for _ in range(3):
        design = {"G1_kp": rng.uniform(0.5, 20), "G1_ki": rng.uniform(0.1, 20),
                  "G2_kp": rng.uniform(0.5, 20), "G2_ki": rng.uniform(0.1, 20)}
        ours = qftopt_elements(spec, family, design, omega, names + ["L[1]", "L[2]"])
        for m in range(len(family)):
            P, G = documented_member_systems(spec, family, m, design)
            ref = {k: response(v, omega) for k, v in closed_loop_elements(P, G).items()}
            for name in names:
                kind, i, j = name[:name.index("[")], int(name[-4]), int(name[-2])
                want = ref[kind][i - 1, j - 1]
                np.testing.assert_allclose(ours[name][m], want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
            for i in (1, 2):  # the equivalent loop: 1 + L[i] = 1/S[i,i]
                want = 1.0 / ref["S"][i - 1, i - 1] - 1.0
                np.testing.assert_allclose(ours[f"L[{i}]"][m], want, rtol=1e-9)


def test_2x2_closed_loop_poles_equal_the_minimal_interconnection_and_so_do_the_verdicts():
    """With the couplings uncertain, det K = k1·k2 − c12·c21 changes sign over the box: with
    integral action in both loops the members with det K < 0 are unstable (the Niederlinski
    index), the others stable for moderate gains. Per member, the roots of the characteristic
    polynomial equal the eigenvalues of python-control's closed loop on a minimal realization,
    and the checker's verdict on the design members equals theirs."""
    params = dict(DOCUMENTED_PARAMETERS, c12={"min": 0.3, "max": 2.0}, c21={"min": 0.2, "max": 2.0})
    spec = qftopt.load_spec(documented_spec(parameters=params))
    family = mem.random_members(spec, 12, seed=5)
    rng = np.random.default_rng(9)
    seen = set()
    settings = spec.check.__class__(random_members=0, worst_case_search=False, instability_search=False,
                                    loop_margins=False)
    for _ in range(4):
        design = {"G1_kp": rng.uniform(0, 100), "G1_ki": rng.uniform(0.1, 100),
                  "G2_kp": rng.uniform(0, 100), "G2_ki": rng.uniform(0.1, 100)}
        chi = transfer_functions(spec, family, design, spec.stability_functions())["characteristic"]
        for m in range(len(family)):
            P, G = documented_member_systems(spec, family, m, design)
            want = np.sort_complex(control.feedback(P * G, np.eye(2)).poles())
            got = np.sort_complex(chi.member(m)[2])
            np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9)
            seen.add(bool(np.all(want.real < 0)))
        design_members = mem.design_members(spec)
        stable = []
        for m in range(len(design_members)):
            P, G = documented_member_systems(spec, design_members, m, design)
            stable.append(bool(np.all(control.feedback(P * G, np.eye(2)).poles().real < 0)))
        assert qftopt.check(spec, design, settings).stable == all(stable)
    assert seen == {True, False}  # both verdicts were exercised


STATE_SPACE_3X3 = {
    "parameters": {"u": {"min": 0.8, "max": 1.2}, "w": {"min": 1.5, "max": 2.5}},
    "plant": {"A": [[-1, "u", 0, 0], [0, -2, 1, 0], [0, 0, -3, "w"], [0.5, 0, 0, -1.5]],
              "B": [[1, 0, 0], [0, 1, 0.2], [0, 0, 1], [0.3, 0, 0]],
              "C": [[1, 0, 0, 0], [0, 1, 0, 0.4], [0, 0, 1, 0]]},
    "controller": {"matrix": [
        [{"name": "K1", "structure": "pi"}, "c12", 0],
        [0, {"name": "K2", "structure": "lead_lag", "k": {"min": 0.1, "max": 50}}, 0],
        [0, "c32/(s + 4)", {"name": "K3", "structure": "pi"}]]},
    "prefilter": {"diagonal": [{"name": "F1", "structure": "lead_lag"}, 1, "1/(s/5 + 1)"]},
    "tunables": {"c12": {"min": -1, "max": 1}, "c32": {"min": -2, "max": 2}},
    "specs": [{"name": "x", "kind": "upper", "expr": "T[1,1]", "bound": 100, "omega": {"min": 0.01, "max": 100}}],
    "objective": "K1_kp",
}


def test_3x3_state_space_elements_and_poles_equal_python_control():
    """A state-space plant with parameters in A, a full matrix controller with fixed and tuned
    entries, a prefilter: every element and the closed-loop poles."""
    spec = qftopt.load_spec(copy.deepcopy(STATE_SPACE_3X3))
    assert spec.mimo.state_space and not spec.mimo.diagonal
    family = mem.random_members(spec, 4, seed=2)
    rng = np.random.default_rng(3)
    omega = np.array([0.02, 0.5, 3.0, 40.0])
    names = [f"{k}[{i},{j}]" for k in ("S", "T", "SP", "GS") for i in (1, 2, 3) for j in (1, 2, 3)]
    for _ in range(2):
        design = {name: rng.uniform(t.min, t.max) if not t.log else np.exp(rng.uniform(np.log(t.min), np.log(t.max)))
                  for name, t in spec.tunables.items()}
        ours = qftopt_elements(spec, family, design, omega, names)
        chi = transfer_functions(spec, family, design, spec.stability_functions())["characteristic"]
        d = design
        for m in range(len(family)):
            u, w = family.values["u"][m], family.values["w"][m]
            A = np.array([[-1, u, 0, 0], [0, -2, 1, 0], [0, 0, -3, w], [0.5, 0, 0, -1.5]])
            B = np.array([[1, 0, 0], [0, 1, 0.2], [0, 0, 1], [0.3, 0, 0]])
            C = np.array([[1, 0, 0, 0], [0, 1, 0, 0.4], [0, 0, 1, 0]])
            P = control.ss(A, B, C, np.zeros((3, 3)))
            lead = control.tf([d["K2_k"] / d["K2_z1"], d["K2_k"]], [1 / d["K2_p1"], 1])
            G = stacked([[control.tf([d["K1_kp"], d["K1_ki"]], [1, 0]), control.tf([d["c12"]], [1]), None],
                         [None, lead, None],
                         [None, control.tf([d["c32"]], [1, 4]), control.tf([d["K3_kp"], d["K3_ki"]], [1, 0])]])
            F = stacked([[control.tf([d["F1_k"] / d["F1_z1"], d["F1_k"]], [1 / d["F1_p1"], 1]), None, None],
                         [None, control.tf([1], [1]), None], [None, None, control.tf([1], [1 / 5, 1])]])
            ref = {k: response(v, omega) for k, v in closed_loop_elements(P, G, F).items()}
            for name in names:
                kind, i, j = name[:name.index("[")], int(name[-4]), int(name[-2])
                want = ref[kind][i - 1, j - 1]
                np.testing.assert_allclose(ours[name][m], want, rtol=1e-9, atol=1e-9 * np.abs(ref[kind]).max())
            # the stacked controller realizes each entry on its own, as the convention counts it
            want = np.sort_complex(control.feedback(P * G, np.eye(3)).poles())
            got = np.sort_complex(chi.member(m)[2])
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)


def test_a_plant_pole_no_loop_sees_stays_a_closed_loop_pole():
    """P = [[1/(s+1), 1/(s-1)], [0, 1/(s+2)]] with a diagonal controller: the unstable pole of
    P[1,2] is in no principal minor, so det(I + PG) never shows it (a decentralized fixed mode);
    the characteristic polynomial keeps it for every controller."""
    data = documented_spec(plant=[["1/(s + 1)", "1/(s - 1)"], [0, "1/(s + 2)"]], parameters={"q": 1})
    spec = qftopt.load_spec(data)
    design = {"G1_kp": 5.0, "G1_ki": 2.0, "G2_kp": 3.0, "G2_ki": 1.0}
    chi = transfer_functions(spec, mem.nominal(spec), design, spec.stability_functions())["characteristic"]
    assert np.any(np.abs(chi.member(0)[2] - 1.0) < 1e-12)
    det = transfer_functions(spec, mem.nominal(spec), design, {"D": ex.Name("det_I_PG")})["D"]
    assert not np.any(np.abs(det.member(0)[1] - 1.0) < 1e-6)  # det(I + PG) alone does not show it
    P = stacked([[control.tf(1, [1, 1]), control.tf(1, [1, -1])], [None, control.tf(1, [1, 2])]])
    G = stacked([[control.tf([5, 2], [1, 0]), None], [None, control.tf([3, 1], [1, 0])]])
    assert np.max(control.feedback(P * G, np.eye(2)).poles().real) == pytest.approx(1.0, abs=1e-9)
    assert not qftopt.check(spec, design).stable


# ------------------------------------------------------------------------- delays: the Nyquist count


WOOD_BERRY = """
parameters:
  g: {min: 0.9, max: 1.1}
plant:
  - [12.8*g*exp(-1*s)/(16.7*s + 1), -18.9*exp(-3*s)/(21*s + 1)]
  - [6.6*exp(-7*s)/(10.9*s + 1), -19.4*g*exp(-3*s)/(14.4*s + 1)]
controller:
  diagonal:
    - {name: G1, structure: pi, kp: {min: 0, max: 5}, ki: {min: 0, max: 5}}
    - {name: G2, structure: pi, kp: {min: -5, max: 0}, ki: {min: -5, max: 0}}
specs:
  - {name: m1, kind: upper, expr: "S[1,1]", bound: 2, omega: {min: 0.001, max: 10}}
objective: G1_kp
"""


def pade_verdicts(family, design, order=8) -> list:
    """Closed-loop stability of the Wood–Berry column with Padé models of the delays (python-control)."""
    out = []
    for m in range(len(family)):
        g = family.values["g"][m]

        def entry(k, tau, T):
            num, den = control.pade(tau, order)
            return control.tf([k], [T, 1]) * control.tf(num, den)

        P = stacked([[entry(12.8 * g, 1, 16.7), entry(-18.9, 3, 21)], [entry(6.6, 7, 10.9), entry(-19.4 * g, 3, 14.4)]])
        G = stacked([[control.tf([design["G1_kp"], design["G1_ki"]], [1, 0]), None],
                     [None, control.tf([design["G2_kp"], design["G2_ki"]], [1, 0])]])
        out.append(bool(np.all(control.feedback(P * G, np.eye(2)).poles().real < 0)))
    return out


def test_delayed_loop_nyquist_verdicts_equal_pade_models():
    """The BLT PI settings of the Wood–Berry column (W. L. Luyben, Ind. Eng. Chem. Process Des.
    Dev. 25 (1986) 654: Kc = 0.375, τI = 8.29; Kc = −0.075, τI = 23.6) scaled from 0.5 to 6 times:
    the multivariable Nyquist count on det(I + PG) agrees, member by member, with the closed
    loop of Padé models of order 8 of the delays."""
    spec = qftopt.load_spec(yaml.safe_load(WOOD_BERRY))
    assert not spec.mimo.rational
    family = mem.concat([mem.design_members(spec), mem.random_members(spec, 6, seed=1)])
    from qftopt.verify.stability import check_stability

    seen = set()
    for scale in (0.5, 1.0, 2.5, 6.0):
        design = {"G1_kp": 0.375 * scale, "G1_ki": 0.375 / 8.29 * scale,
                  "G2_kp": -0.075 * scale, "G2_ki": -0.075 / 23.6 * scale}
        pade = pade_verdicts(family, design)
        result = check_stability(spec, family, design, spec.stability_functions(), lambda i: {"i": i})
        assert result.method == "multivariable nyquist"
        unstable = {e["member"]["i"] for e in result.unstable_members}
        assert result.unstable_count == sum(not p for p in pade)
        assert unstable == {i for i, p in enumerate(pade) if not p} or result.unstable_count > 10
        seen.add(result.stable)
    assert seen == {True, False}


# ------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("change, path, words", [
    ({"plant": [["1/(s+1)", "1/(s+2)"], ["1/(s+3)"]]}, "plant[1]", "square"),
    ({"plant": [["1/(s+1)"] * 5] * 5}, "plant", "up to 4 x 4"),
    ({"specs": [{"name": "x", "kind": "upper", "expr": "S[3,1]", "bound": 1, "omega": {"min": 1, "max": 2}}]},
     "specs[0].expr", "index 3 is outside 1..2"),
    ({"specs": [{"name": "x", "kind": "upper", "expr": "X[1,1]", "bound": 1, "omega": {"min": 1, "max": 2}}]},
     "specs[0].expr", "unknown element X[1,1]"),
    ({"specs": [{"name": "x", "kind": "upper", "expr": "L[1,2]", "bound": 1, "omega": {"min": 1, "max": 2}}]},
     "specs[0].expr", "L takes one index"),
    ({"specs": [{"name": "x", "kind": "upper", "expr": "T[0,1]", "bound": 1, "omega": {"min": 1, "max": 2}}]},
     "specs[0].expr", "1-based"),
    ({"controller": {"diagonal": [{"name": "G1", "structure": "pi"}]}}, "controller.diagonal", "expected 2 entries"),
    ({"controller": {"diagonal": [{"name": "G1", "structure": "pi", "kp": {"min": -1, "max": 1}},
                                  {"name": "G2", "structure": "pi"}]}}, "controller.diagonal[0].kp", "sign change"),
    ({"controller": {"matrix": [[1, 0]]}}, "controller.matrix", "expected 2 rows"),
    ({"plant": [["k1*G1_kp/(s + a)", 0], [0, "1/(s+1)"]]}, "plant[0][0]", "not on tunables"),
])
def test_bad_loop_input_is_one_spec_error_with_the_key_path(change, path, words):
    err = error_of(documented_spec(**change))
    assert err.path == path and words in err.message, str(err)
    assert "\n" not in str(err)


def test_bad_loop_input_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    data = documented_spec(specs=[{"name": "x", "kind": "upper", "expr": "S[3,1]", "bound": 1,
                              "omega": {"min": 1, "max": 2}}])
    bad.write_text(yaml.safe_dump(data))
    out = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "specs[0].expr" in lines[0] and "Traceback" not in out.stderr


# ------------------------------------------------------------------------- a solve


def test_2x2_solve_is_verified_and_its_verdict_is_python_controls():
    data = documented_spec(check={"random_members": 200}, solve={"starts": 2, "screen_points": 64})
    result = qftopt.solve(data, progress=None)
    assert result.status == "verified"
    spec = qftopt.load_spec(data)
    family = mem.design_members(spec)
    for m in range(len(family)):
        P, G = documented_member_systems(spec, family, m, result.design)
        assert np.all(control.feedback(P * G, np.eye(2)).poles().real < 0)
        S11 = response(closed_loop_elements(P, G)["S"], np.logspace(-2, 2, 200))[0, 0]
        assert np.abs(S11).max() <= 1.6 * 10 ** (0.01 / 20)


# ------------------------------------------------------------------------- measured entries


def test_measured_entry_nyquist_verdicts_equal_the_rational_plants(tmp_path):
    """P[1,1] given as data measured from k/(s + 1) for three gains k; the other entries rational.
    The Nyquist count on det(I + PG) at the measured frequencies gives the verdicts the exact
    characteristic polynomial of the same plants gives (python-control's closed-loop poles)."""
    gains = [1.0, 4.0, 40.0]
    omega = np.logspace(-3, 4, 2000)
    rows = ["member,omega,real,imag"]
    for m, k in enumerate(gains):
        h = k / (1j * omega + 1)
        rows += [f"m{m},{float(w)!r},{float(v.real)!r},{float(v.imag)!r}" for w, v in zip(omega, h)]
    (tmp_path / "p11.csv").write_text("\n".join(rows) + "\n")
    data = {"plant": [[{"frd": "p11.csv"}, "2/(s + 3)"], ["-3/(s + 2)", "1/(s + 1)"]],
            "controller": {"diagonal": [{"name": "G1", "structure": "pi"}, {"name": "G2", "structure": "pi"}]},
            "specs": [{"name": "m", "kind": "upper", "expr": "S[1,1]", "bound": 10, "omega": {"min": 0.01, "max": 10}}],
            "objective": "G1_kp"}
    path = tmp_path / "measured.yaml"
    path.write_text(yaml.safe_dump(data))
    spec = qftopt.load_spec(str(path))
    assert not spec.mimo.rational
    from qftopt.verify.stability import check_stability

    family = mem.design_members(spec)
    seen = set()
    for design in ({"G1_kp": 1.0, "G1_ki": 0.5, "G2_kp": 1.0, "G2_ki": 0.5},
                   {"G1_kp": 0.2, "G1_ki": 3.0, "G2_kp": 0.1, "G2_ki": 4.0}):
        result = check_stability(spec, family, design, spec.stability_functions(), lambda i: {"i": i})
        assert result.method == "multivariable nyquist" and result.undecided_count == 0
        unstable = {e["member"]["i"] for e in result.unstable_members}
        for m, k in enumerate(gains):
            P = stacked([[control.tf([k], [1, 1]), control.tf([2], [1, 3])],
                         [control.tf([-3], [1, 2]), control.tf([1], [1, 1])]])
            G = stacked([[control.tf([design["G1_kp"], design["G1_ki"]], [1, 0]), None],
                         [None, control.tf([design["G2_kp"], design["G2_ki"]], [1, 0])]])
            stable = bool(np.all(control.feedback(P * G, np.eye(2)).poles().real < 0))
            assert (m not in unstable) == stable
            seen.add(stable)
    assert seen == {True, False}


@pytest.mark.slow
def test_2x2_certified():
    """The documented 2 × 2 with a PI design: every spec and the characteristic polynomial are
    proved over the whole box (the checker finds +4.085 and +7.670 dB at its worst members)."""
    data = documented_spec(certify={"executor": "serial"})
    design = {"G1_kp": 2.0, "G1_ki": 1.0, "G2_kp": 3.0, "G2_ki": 0.5}
    from qftopt.certify import certify

    cert = certify(qftopt.load_spec(data), design)
    assert cert.status == "certified"
    assert cert.stability["loops"]["characteristic"]["status"] == "certified"
    assert 4.0 < cert.worst_margin_lower_bound_db <= 4.086


# ------------------------------------------------------------------------- the views


def test_each_loops_chart_shows_its_equivalent_loop_and_the_specs_margins_on_it():
    """Loop i's Nichols chart draws G[i,i]·Peq[i] of the nominal member: python-control's
    1/S[i,i] − 1 of the same closed loop (the equivalent loop, the other loop closed); the
    margins the chart's bounds give that loop at each design frequency are the exact margins
    of S[1,1] on the template members with the whole loop closed, and one figure per loop."""
    from qftopt import report
    from qftopt.views import loops
    from qftopt.views.settings import nominal_loop

    spec = qftopt.load_spec(documented_spec())
    design = {"G1_kp": 2.0, "G1_ki": 1.0, "G2_kp": 3.0, "G2_ki": 0.5}
    omega = np.array([0.05, 0.7, 3.0, 20.0])
    nom = mem.nominal(spec)
    P, G = documented_member_systems(spec, nom, 0, design)
    S = response(closed_loop_elements(P, G)["S"], omega)
    for i in (0, 1):
        ours = nominal_loop(spec, design, loops.loop_settings(spec, i), omega)
        np.testing.assert_allclose(ours, 1 / S[i, i] - 1, rtol=1e-9)
    bounds = loops.loop_bounds(spec, design)
    b = bounds[0]
    on_chart = b.loop_margins(spec, design, loops.loop_settings(spec, 0))["rs1"]
    template = b.template
    direct = []
    for w in b.omega:
        worst = np.inf
        for m in range(len(template.family)):
            Pm, Gm = documented_member_systems(spec, template.family, m, design)
            s11 = response(closed_loop_elements(Pm, Gm)["S"], [w])[0, 0, 0]
            worst = min(worst, 20 * np.log10(1.6) - 20 * np.log10(abs(s11)))
        direct.append(worst)
    assert len(template.family) > 1 and np.isfinite(on_chart).all()
    np.testing.assert_allclose(on_chart, direct, atol=1e-6)
    makers = report.figure_makers(spec, {"d": {"design": design, "loop_bounds": bounds, "bounds": bounds[0]}})
    assert {"nichols_d_loop1", "nichols_d_loop2"} <= set(makers)
