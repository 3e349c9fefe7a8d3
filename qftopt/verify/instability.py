"""Instability search: the least stable member of the continuous box, near the sampled ones.

Sampled members can miss a small unstable region of the parameter box (two lightly damped
modes that coalesce, ``specs/flexible_pocket.yaml``: unstable on 1.8e-4 of its box, away from
every vertex). From the :data:`STARTS` least stable sampled members, a bounded local search
(L-BFGS-B over the members' unit coordinates, forward-difference gradients evaluated in one
batched call per iterate) maximizes the largest real part of the exact closed-loop poles
(:func:`qftopt.evaluate.response.transfer_functions`). The members it ends on with a pole at
``Re ≥ 0`` are returned, for the stability check to judge and report like any other member.

Closed loops with a delay (no finite pole list) and specs over measured data are not
searched: the Nyquist count judges their sampled members only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from qftopt.errors import SpecError
from qftopt.evaluate.response import transfer_functions
from qftopt.expressions.zpk import NotRational
from qftopt.spec import members as mem
from qftopt.spec.members import Family
from qftopt.spec.format import Spec

STARTS = 2
"""Least stable sampled members the search starts from."""

ITERATIONS = 25
"""L-BFGS-B iterations per start at most."""

STEP = 1e-6
"""Forward-difference step in unit box coordinates."""

DISTINCT = 1e-4
"""Members the search ends on closer than this (unit box coordinates) count as one."""

ORIGIN = "instability search"
"""The ``origin`` of the members the search adds."""


@dataclass
class InstabilitySearch:
    """What the instability search did.

    Attributes
    ----------
    searched : bool
        Whether it ran (``reason`` says why not).
    starts : int
        Sampled members it started from.
    max_real_pole : float
        The largest closed-loop pole real part it reached (1/s); ``-inf`` if it did not run.
    unstable_found : int
        Members it found with a pole at ``Re ≥ 0`` (added to the checked members).
    reason : str
    """

    searched: bool = False
    starts: int = 0
    max_real_pole: float = float("-inf")
    unstable_found: int = 0
    reason: str = ""
    members: list = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        """Plain data (the ``instability_search`` of the JSON report), without the members."""
        return {"searched": self.searched, "starts": self.starts, "max_real_pole": self.max_real_pole,
                "unstable_found": self.unstable_found, "reason": self.reason}


def max_real_parts(tfs: dict, n: int) -> np.ndarray:
    """Per member, the largest real part of any pole of the exact forms ``tfs`` (1/s)."""
    out = np.full(n, -np.inf)
    for tf in tfs.values():
        poles = tf.poles
        if poles.shape[1]:
            re = np.where(np.isnan(poles), -np.inf, poles.real)
            out = np.maximum(out, re.max(axis=1))
    return out


def search_instability(spec: Spec, family: Family, design: dict, nodes: dict, tfs: dict) -> InstabilitySearch:
    """Search the continuous box for an unstable member, from the least stable of ``family``.

    Parameters
    ----------
    nodes : dict
        Closed-loop function name → expression (the functions the specs use).
    tfs : dict
        Their exact forms for ``family`` (``None`` for a delayed closed loop).

    Returns
    -------
    InstabilitySearch
        ``members`` holds the unstable members found (a list of one-member families).
    """
    out = InstabilitySearch()
    names = [name for name, tf in tfs.items() if tf is not None]
    if not spec.uncertain:
        out.reason = "no uncertain parameter"
        return out
    if spec.measured:
        out.reason = "measured data: the Nyquist count judges the sampled members"
        return out
    if not names:
        out.reason = "delayed closed loops: the Nyquist count judges the sampled members"
        return out
    rational = {name: tfs[name] for name in names}
    sampled = max_real_parts(rational, len(family))
    if np.any(sampled >= 0):
        out.reason = "sampled members are already unstable"
        return out
    if not np.isfinite(sampled).any():
        out.reason = "the closed loops have no poles"
        return out
    order = np.argsort(-sampled, kind="stable")[:STARTS]
    order = order[np.isfinite(sampled[order])]  # a member without poles has nothing to move
    u_all = mem.unit_coordinates(spec, family)
    k = u_all.shape[1]
    sub = {name: nodes[name] for name in names}
    out.searched, out.starts = True, len(order)
    best = float(np.max(sampled[order]))
    found: list = []
    for i in order:
        scenario = family.scenario[i]
        scale = max(abs(float(sampled[i])), 1e-12)

        def values(points: np.ndarray, scenario=scenario) -> np.ndarray:
            fam = mem.from_unit(spec, scenario, points, ORIGIN)
            try:
                forms = transfer_functions(spec, fam, design, sub)
            except (SpecError, NotRational, ZeroDivisionError, FloatingPointError):
                return np.full(len(points), -np.inf)
            return max_real_parts(forms, len(points))

        def fun_and_grad(x, values=values, scale=scale):
            steps = np.where(x + STEP <= 1.0, STEP, -STEP)  # stay inside the box
            v = values(np.vstack([x, x + np.diag(steps)]))
            v = np.where(np.isfinite(v), v, -1e6 * scale)
            return float(-v[0] / scale), -(v[1:] - v[0]) / (steps * scale)

        res = minimize(fun_and_grad, u_all[i], jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * k,
                       options={"maxiter": ITERATIONS})
        x = np.clip(res.x, 0.0, 1.0)
        reached = float(values(x[None, :])[0])
        best = max(best, reached)
        if reached >= 0 and not any(s == scenario and np.allclose(x, y, rtol=0, atol=DISTINCT) for s, y in found):
            found.append((scenario, x))
            out.members.append(mem.from_unit(spec, scenario, x[None, :], ORIGIN))
    out.max_real_pole = best
    out.unstable_found = len(out.members)
    return out
