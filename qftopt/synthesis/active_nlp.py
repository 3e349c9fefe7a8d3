"""The Ipopt problem on the active samples, with hand-assembled exact derivatives.

Every constraint row is affine in the per-sample dB values ``v_q = 20log10|f(x, d_q)|`` and
in the decision vector ``z = [x, epigraph variables, t]``::

    g = A v(x) + L z + c

(``A``, ``L``, ``c`` constant and sparse: a sign per bound row, ``−1`` on the epigraph or
least-violation variable, the bound itself). So the constraint Jacobian is
``[A ∂v/∂x, 0] + L`` and the Hessian of the Lagrangian lives in the ``x`` block only:
``σ∇²obj(x) + Σ_q (Aᵀλ)_q ∇²v_q(x)``. Both are built from the SX per-sample gradient and
Hessian of :class:`~qftopt.synthesis.nlp.SpecModel`, mapped over the samples (the Hessians with the
output summed), and handed to ``nlpsol`` as ``jac_g`` and ``hess_lag``. They are the exact
derivatives CasADi would generate, without differentiating the mapped MX graph at every
iteration. Measured with CasADi's timing statistics on one serial solve of the paper: Hessian
0.73 s in 368 calls before, 0.15 s in 376 calls with these; Jacobian 0.32 s before, 0.06 s.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from qftopt.kinds import kind_of
from qftopt.synthesis.nlp_stability import ROW_FLOOR, mapped

IPOPT_DEFAULTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
                  "ipopt.max_iter": 300, "ipopt.constr_viol_tol": 1e-7, "ipopt.mu_strategy": "adaptive"}
"""Ipopt options of every solve (quiet; tight tolerances for a verdict within 0.01 dB)."""


class _Rows:
    """Triplets of the constant matrices ``A`` (rows × samples) and ``L`` (rows × z) and ``c``."""

    def __init__(self):
        self.a: tuple = ([], [], [])
        self.l: tuple = ([], [], [])
        self.c: list = []
        self.n_rows = 0

    def add(self, count: int, c) -> np.ndarray:
        """Append ``count`` rows with constant ``c``; returns their indices."""
        rows = np.arange(self.n_rows, self.n_rows + count)
        self.n_rows += count
        self.c.append(np.broadcast_to(np.asarray(c, dtype=float), (count,)))
        return rows

    @staticmethod
    def _put(target: tuple, rows, cols, value) -> None:
        rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
        target[0].extend(rows.tolist())
        target[1].extend(cols.tolist())
        target[2].extend(np.broadcast_to(np.asarray(value, dtype=float), rows.shape).tolist())

    def on_sample(self, rows, samples, value) -> None:
        self._put(self.a, rows, samples, value)

    def on_variable(self, rows, cols, value) -> None:
        self._put(self.l, rows, cols, value)

    def matrices(self, n_samples: int, n_z: int, t_col: int | None) -> tuple[ca.DM, ca.DM, np.ndarray]:
        """``A``, ``L`` (with the least-violation column ``-1`` resolved to ``t_col``) and ``c``."""
        lr, lc, lv = self.l
        lc = [t_col if c == -1 else c for c in lc]
        a = ca.DM.triplet(self.a[0], self.a[1], ca.DM(self.a[2]), self.n_rows, n_samples)
        l_mat = ca.DM.triplet(lr, lc, ca.DM(lv), self.n_rows, n_z)
        c = np.concatenate(self.c) if self.c else np.zeros(0)
        return a, l_mat, c


class ActiveNLP:
    """One Ipopt problem on the active samples (rebuilt when the active set changes).

    Parameters
    ----------
    sets : list of SampleSet
        Every spec's candidate samples.
    active : list of int arrays
        Per spec, the flat sample indices (member-major) in the NLP.
    bounds : tuple of arrays
        Lower and upper bounds of the scaled tunables.
    objective : casadi.Function
        Objective of the scaled tunables (SX).
    obj_scale : float
        The objective is divided by it, so Ipopt sees O(1) values.
    least_violation : bool
        Minimize ``t``, the largest violation (dB), instead; every row gets ``− t``.
    ipopt : dict
        Options over :data:`IPOPT_DEFAULTS`.
    stability : list of tuple, optional
        ``(pattern, members)`` pairs of a :class:`~qftopt.synthesis.nlp_stability.StabilitySet`: the
        Liénard–Chipart rows of those members (positions within the pattern) enter as
        ``ROW_FLOOR − row ≤ 0``, hard in both modes.

    Attributes
    ----------
    keys : list of tuple
        One key per constraint row, to carry multipliers to the next NLP.
    size : dict
        ``variables`` and ``constraints``.
    """

    def __init__(self, sets: list, active: list, bounds: tuple, objective: ca.Function, obj_scale: float,
                 least_violation: bool, ipopt: dict, stability: list | None = None):
        self.sets, self.bounds = sets, bounds
        n = len(bounds[0])
        self.rows = rows = _Rows()
        self.least_violation = least_violation
        self.n_z = n
        self.keys: list = []
        self.epi_layout: list = []   # (spec index, frequency columns): its lo then hi variables in z
        blocks = []                  # (model, data DM (2·slots × m), sample offset, m)
        n_samples = 0
        for k, (ss, act) in enumerate(zip(sets, active)):
            m = len(act)
            if m == 0:
                continue
            q = np.arange(n_samples, n_samples + m)
            blocks.append((ss.model, ca.DM(ss.data[act].T), n_samples, m))
            n_samples += m
            kind_of(ss.model.item).nlp_rows(self, k, ss, act, q)
        t_col = self.new_variables(1) if least_violation else -1  # the least-violation column, last
        n_z = self.n_z
        a, l_mat, c = rows.matrices(n_samples, n_z, t_col)
        self.n_x, self.n_epi = n, n_z - n - (1 if least_violation else 0)

        z = ca.MX.sym("z", n_z)
        x = z[:n]
        p = ca.MX.sym("p", 0)

        def values(with_gradient: bool):
            vals, grads = [], []
            for model, data, _, m in blocks:
                if with_gradient:
                    v, gr = mapped(model.f_db_grad, m)(x, data)
                    grads.append(gr.T)
                else:
                    v = mapped(model.f_db, m)(x, data)
                vals.append(v.T)
            v = ca.vertcat(*vals) if vals else ca.MX(0, 1)
            return v, (ca.vertcat(*grads) if grads else ca.MX(0, n))

        def constraints(v):
            return ca.mtimes(a, v) + ca.mtimes(l_mat, z) + ca.DM(c) if rows.n_rows else ca.MX(0, 1)

        stab = []  # (pattern, data DM (d × m), first row, m)
        n_stab = 0
        for pat, where in stability or []:
            if len(where) == 0:
                continue
            stab.append((pat, ca.DM(pat.data[where].T), rows.n_rows + n_stab, len(where)))
            n_stab += pat.n_rows * len(where)
            self.keys += [("st", pat.factor, pat.low, pat.high, int(pat.members[i]), j)
                          for i in where for j in range(pat.n_rows)]

        def stab_rows(with_jacobian: bool):
            vals, jacs = [], []
            for pat, data, _, m in stab:
                if with_jacobian:
                    r, jr_t = mapped(_transposed_jacobian(pat.jac), m)(x, data)
                    jacs.append(-jr_t.T)  # the members' Jacobians one below the other
                else:
                    r = mapped(pat.fn, m)(x, data)
                vals.append(ROW_FLOOR - ca.reshape(r, pat.n_rows * m, 1))
            v = ca.vertcat(*vals) if vals else ca.MX(0, 1)
            return v, (ca.vertcat(*jacs) if jacs else ca.MX(0, n))

        v, _ = values(False)
        g = ca.vertcat(constraints(v), stab_rows(False)[0])
        v, dv = values(True)
        jac = ca.horzcat(ca.mtimes(a, dv), ca.MX(rows.n_rows, n_z - n)) + l_mat
        sv, sj = stab_rows(True)
        jac = ca.vertcat(jac, ca.horzcat(sj, ca.MX(n_stab, n_z - n)))
        jac_g = ca.Function("jac_g", [z, p], [ca.vertcat(constraints(v), sv), jac])

        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", rows.n_rows + n_stab)
        weights = ca.mtimes(a.T, lam_g[:rows.n_rows])
        xs = ca.SX.sym("x", n)
        if least_violation:
            f_obj = z[t_col]
            h_x = ca.MX(n, n)
        else:
            f_scaled, f_hess = _scaled_objective(objective, obj_scale, n)
            f_obj = f_scaled(x)
            h_x = lam_f * f_hess(x)
        for model, data, offset, m in blocks:
            h_x = h_x + mapped(model.f_db_hess, m, summed=True)(x, data, weights[offset:offset + m].T)
        for pat, data, first, m in stab:
            w = -ca.reshape(lam_g[first:first + pat.n_rows * m], pat.n_rows, m)
            h_x = h_x + mapped(pat.hess, m, summed=True)(x, data, w)
        hess = ca.triu(ca.diagcat(h_x, ca.MX(n_z - n, n_z - n)))
        hess_lag = ca.Function("hess_lag", [z, p, lam_f, lam_g], [hess])

        self.lbg = np.full(rows.n_rows + n_stab, -np.inf)
        self.ubg = np.zeros(rows.n_rows + n_stab)
        opts = dict(IPOPT_DEFAULTS, jac_g=jac_g, hess_lag=hess_lag)
        opts.update({f"ipopt.{k}" if not k.startswith("ipopt.") else k: v for k, v in ipopt.items()})
        self.problem = {"x": z, "f": f_obj, "g": g}
        self.g_at = ca.Function("g", [z, p], [g])
        self.jac_g, self.hess_lag = jac_g, hess_lag
        self.solver = ca.nlpsol("qft", "ipopt", self.problem, opts)
        self.size = {"variables": int(n_z), "constraints": int(rows.n_rows + n_stab),
                     "stability_constraints": int(n_stab)}

    def new_variables(self, count: int) -> int:
        """Append ``count`` variables to ``z`` (epigraph or least-violation); the first one's index."""
        first = self.n_z
        self.n_z += count
        return first

    def solve(self, x0: np.ndarray, warm: dict | None = None, local: bool = False,
              t_floor: float = -np.inf) -> tuple[np.ndarray, dict]:
        """Solve from ``x0``; ``warm`` (from a previous solve's ``info["warm"]``) supplies multipliers.

        ``local`` (least violation, cold): start ``t`` at ``x0``'s own largest row violation
        instead of 10 dB, so that Ipopt improves on ``x0`` from there; for refining a design
        (an exchange round's re-solve). From a spread of starts, the high start explores better
        (the small servo of ``tests/test_solve.py`` finds a feasible design only that way).
        ``t_floor`` (least violation): ``t`` is not pushed below it, so the solve stops at a
        design that meets every row by ``−t_floor`` dB near ``x0`` instead of the most central one.

        Returns
        -------
        x : array
            The scaled tunables, clipped to their bounds.
        info : dict
            ``status``, ``iterations``, ``t`` (least violation, else None) and ``warm``.
        """
        lbx, ubx = self.bounds
        z0 = [x0]
        lbz, ubz = [lbx], [ubx]
        for k, freqs in self.epi_layout:
            vals = self.sets[k].values_db(x0)[:, freqs]
            z0 += [vals.min(axis=0), vals.max(axis=0)]
            lbz += [np.full(len(freqs), -np.inf)] * 2
            ubz += [np.full(len(freqs), np.inf)] * 2
        cold = not (warm and warm.get("t") is not None)
        if self.least_violation:
            z0.append([max(10.0 if cold else warm["t"], t_floor)])
            lbz.append([t_floor])
            ubz.append([np.inf])
        z0 = np.concatenate(z0)
        if self.least_violation and cold and local:
            z0[-1] = 0.0
            z0[-1] = max(float(np.max(np.asarray(self.g_at(z0, [])).ravel(), initial=0.0)), t_floor)
            if np.isfinite(t_floor):  # a feasibility solve: never worse than its start
                ubz[-1] = [z0[-1] + 1.0]
        args = {}
        if warm is not None:
            lam = warm["lam_g"]
            args["lam_g0"] = np.array([lam.get(key, 0.0) for key in self.keys])
            lam_x = np.zeros(len(z0))
            lam_x[: self.n_x] = warm["lam_x"]
            args["lam_x0"] = lam_x
        sol = self.solver(x0=z0, lbx=np.concatenate(lbz), ubx=np.concatenate(ubz),
                          lbg=self.lbg, ubg=self.ubg, **args)
        stats = self.solver.stats()
        z = np.asarray(sol["x"]).ravel()
        t = float(z[-1]) if self.least_violation else None
        info = {"status": stats.get("return_status", "unknown"), "iterations": int(stats.get("iter_count", 0)),
                "t": t,
                "warm": {"lam_g": dict(zip(self.keys, np.asarray(sol["lam_g"]).ravel().tolist())),
                         "lam_x": np.asarray(sol["lam_x"]).ravel()[: self.n_x], "t": t}}
        return np.clip(z[: self.n_x], lbx, ubx), info


_BUILT: dict = {}
"""Functions derived from others, built once: key → (the functions they come from, the result)."""


def _built(key: tuple, sources: tuple, make):
    hit = _BUILT.get(key)
    if hit is None or any(a is not b for a, b in zip(hit[0], sources)):
        if len(_BUILT) > 256:
            _BUILT.clear()
        hit = _BUILT[key] = (sources, make())
    return hit[1]


def _transposed_jacobian(jac: ca.Function) -> ca.Function:
    """``jac(x, d) → (rows, J)`` as ``(rows, Jᵀ)``: mapped over ``m`` members, ``Jᵀ`` side by
    side transposes to the members' Jacobians one below the other (member-major, like the rows)."""
    def make():
        ins = [ca.SX.sym(jac.name_in(i), jac.sparsity_in(i)) for i in range(jac.n_in())]
        rows, j = jac(*ins)
        return ca.Function(f"{jac.name()}_t", ins, [rows, j.T])

    return _built(("jac_t", id(jac)), (jac,), make)


def _scaled_objective(objective: ca.Function, scale: float, n: int) -> tuple:
    """``objective / scale`` and its Hessian as functions of the scaled tunables (SX)."""
    def make():
        xs = ca.SX.sym("x", n)
        obj = objective(xs) / scale
        return ca.Function("obj", [xs], [obj]), ca.Function("obj_hess", [xs], [ca.hessian(obj, xs)[0]])

    return _built(("objective", id(objective), float(scale), n), (objective,), make)
