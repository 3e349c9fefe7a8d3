"""The stability rows of a sampled loop: its held paths as polynomials of ``w`` in the NLP.

The closed-loop functions of a sampled spec are rational in ``w``
(:attr:`~qftopt.spec.sampled.SampledLoop.characteristic`), and ``|z| < 1`` is ``Re w < 0``: the
Liénard–Chipart rows of :mod:`qftopt.synthesis.nlp_stability` keep every sampled member's
discrete closed-loop poles inside the unit circle (with the stability degree σ: ``Re w < −σ``).
A held path has no expression in the member's parameters (its hold equivalent comes from a
matrix exponential), so its polynomial coefficients enter the rows as data, like parameters:
every held path ``k`` is ``N_k(w)/D(w)`` over one shared denominator
(:func:`qftopt.evaluate.discrete.held_coefficients`), so that ``D`` cancels in ``1 + Σ c·N/D``
by identity, as a plant's denominator does in a continuous loop.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from qftopt.evaluate.discrete import held_coefficients, held_names
from qftopt.spec import members as mem
from qftopt.spec.sampled import HELD, W

WIDTH_MEMBERS = 16
"""Seeded random members per scenario, besides the design members, that fix the coefficient count."""


def closed_loops(spec) -> dict:
    """The w-plane closed-loop functions of the spec items, by ``expr_name``."""
    return {item.expr_name: spec.sampled.characteristic[item.expr_name] for item in spec.specs if item.expr is not None}


class HeldCoefficients:
    """The held paths' coefficients as pseudo-parameters of the stability rows.

    Parameters
    ----------
    spec : Spec
        A sampled spec.

    Attributes
    ----------
    names : list of str
        The pseudo-parameters: ``hold·den[j]`` (the shared denominator) and ``hold·k[j]``.
    width : int
        Coefficients per polynomial (the highest degree of any member, plus one).
    """

    def __init__(self, spec):
        self.spec = spec
        family = mem.design_members(spec)
        extra = mem.random_members(spec, WIDTH_MEMBERS, 0)
        if extra is not None:
            family = mem.concat([family, extra])
        den, _ = held_coefficients(spec, family.values)
        self.width = den.shape[1] + 1
        self.paths = held_names(spec)
        self.names = [f"{HELD}den[{j}]" for j in range(self.width)]
        self.names += [f"{name}[{j}]" for name in self.paths for j in range(self.width)]

    def values(self, family) -> dict:
        """Pseudo-parameter name → the members' values."""
        den, nums = held_coefficients(self.spec, family.values)
        if den.shape[1] > self.width:
            raise ValueError(f"a member's held paths have degree {den.shape[1] - 1}, above the {self.width - 1} "
                             "the stability rows were built for")
        out = {}
        for j in range(self.width):
            out[f"{HELD}den[{j}]"] = den[:, j] if j < den.shape[1] else np.zeros(len(den))
            for name in self.paths:
                c = nums[name]
                out[f"{name}[{j}]"] = c[:, j] if j < c.shape[1] else np.zeros(len(c))
        return out

    def leaves(self, params: dict, evaluator) -> dict:
        """The synthetic names as factored rationals of ``evaluator`` (``w``: its variable)."""
        from qftopt.synthesis.nlp_stability import _Rat

        den = len(evaluator.polys)
        evaluator.polys[den] = [params[f"{HELD}den[{j}]"] for j in range(self.width)]
        out = {W: _Rat(ca.SX(1), {0: 1})}
        for name in self.paths:
            key = len(evaluator.polys)
            evaluator.polys[key] = [params[f"{name}[{j}]"] for j in range(self.width)]
            out[name] = _Rat(ca.SX(1), {key: 1, den: -1})
        return out
