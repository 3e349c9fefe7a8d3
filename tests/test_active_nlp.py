"""The NLP's hand-assembled derivatives equal the ones CasADi derives from the same expressions."""

import os

import casadi as ca
import numpy as np
import pytest

import qftopt
from qftopt.synthesis.active_nlp import ActiveNLP
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def paper_solver():
    return Exchange(qftopt.load_spec(os.path.join(ROOT, "specs", "paper.yaml")), SolveOptions())


def _reference_derivatives(nlp: ActiveNLP):
    """CasADi's own Jacobian and upper-triangular Lagrangian Hessian of ``nlp.problem`` (MX AD)."""
    z, f, g = nlp.problem["x"], nlp.problem["f"], nlp.problem["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    hess = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), z)[0])
    return ca.Function("ref", [z, lam_f, lam_g], [g, ca.jacobian(g, z), hess])


@pytest.mark.parametrize("least_violation", [False, True])
def test_jacobian_and_hessian_match_casadi_ad(paper_solver, least_violation):
    solver = paper_solver
    # The hand design (Kp = 20 V/m) as the point where the active rows are picked: it has
    # rows of all three kinds of the paper (upper (11), (14) and the spread (12)).
    x0 = solver.scaling.to_x(solver.spec.reference_designs["hand"])
    active = solver.samples.select(x0, solver.options.near_db)
    assert all(len(a) for a in active)
    nlp = ActiveNLP(solver.samples.sets, active, solver.scaling.bounds(), solver.objective, solver.obj_scale,
                    least_violation, {})
    assert nlp.n_epi > 0
    ref = _reference_derivatives(nlp)
    rng = np.random.default_rng(7)
    lo, hi = solver.scaling.bounds()
    n_z, n_g = nlp.size["variables"], nlp.size["constraints"]
    for _ in range(3):
        z = np.concatenate([lo + rng.uniform(size=len(lo)) * (hi - lo), rng.normal(size=n_z - len(lo))])
        lam_f, lam_g = rng.uniform(0.5, 2.0), rng.uniform(0.0, 1.0, size=n_g)
        g_ref, j_ref, h_ref = (np.asarray(ca.densify(v)) for v in ref(z, lam_f, lam_g))
        g, jac = (np.asarray(ca.densify(v)) for v in nlp.jac_g(z, []))
        hess = np.asarray(ca.densify(nlp.hess_lag(z, [], lam_f, lam_g)))
        # Same expressions, different evaluation order: agreement to rounding (relative 1e-9).
        np.testing.assert_allclose(g, g_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(jac, j_ref, rtol=1e-9, atol=1e-9 * np.abs(j_ref).max())
        np.testing.assert_allclose(hess, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())
        assert np.abs(h_ref).max() > 0  # the Hessian is not trivially zero


def test_custom_derivatives_are_what_ipopt_calls(paper_solver):
    """Ipopt evaluates the supplied Jacobian and Hessian (counted by CasADi), not generated ones."""
    solver = paper_solver
    x0 = solver.scaling.to_x(solver.spec.reference_designs["hand"])
    active = solver.samples.select(x0, solver.options.near_db)
    nlp = ActiveNLP(solver.samples.sets, active, solver.scaling.bounds(), solver.objective, solver.obj_scale,
                    False, {})
    assert nlp.solver.get_function("nlp_hess_l").name() == "hess_lag"
    assert nlp.solver.get_function("nlp_jac_g").name() == "jac_g"


def test_cold_least_violation_refinement_starts_at_the_designs_own_violation(paper_solver):
    """Refining a design (``local=True``), t starts at its largest row violation (not at 10 dB)
    and Ipopt ends no worse than that. From 10 dB, Ipopt wandered far from the design on the
    Table I box: re-solves of one exchange round ended at t = 13.8 dB although the design
    violated those rows by at most 2.26 dB (5 rounds, 19 s; now 2 rounds, 9.6 s)."""
    solver = paper_solver
    x0 = solver.scaling.to_x(solver.spec.reference_designs["pi_only"])  # infeasible at the start
    active = solver.samples.select(x0, solver.options.near_db)
    nlp = ActiveNLP(solver.samples.sets, active, solver.scaling.bounds(), solver.objective, solver.obj_scale,
                    True, {})
    seen = {}
    original = nlp.solver

    class Spy:
        def __call__(self, **kwargs):
            seen.update(kwargs)
            return original(**kwargs)

        def stats(self):
            return original.stats()

    nlp.solver = Spy()
    _, info = nlp.solve(x0, local=True)
    z0 = np.asarray(seen["x0"], dtype=float).copy()
    z0[-1] = 0.0
    start_violation = float(np.max(np.asarray(nlp.g_at(z0, [])).ravel()))
    assert start_violation > 0.3  # the start is infeasible on these rows (0.44 dB on the coarse samples)
    assert seen["x0"][-1] == pytest.approx(start_violation, rel=1e-12)
    assert info["t"] <= start_violation + 1e-7
