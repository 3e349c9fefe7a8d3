"""What a synthesis run returns (:class:`Result`), and the messages that explain it.

The status of a run is decided in one place, :meth:`qftopt.synthesis.rounds.Rounds.result`;
this module holds the result's fields and the words for what the checker found.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qftopt.verify.check import CheckReport


@dataclass
class Result:
    """The outcome of :func:`solve`.

    Attributes
    ----------
    design : dict
        Tunable → value (SI): the optimum, or the least-violation design (``not_found``, ``infeasible``).
    objective : float
    verified : bool
        The full checker's verdict on ``design``.
    stable : bool
    status : str
        ``"verified"``, ``"met_at_design_frequencies"`` (design mode), ``"not_verified"``,
        ``"not_found"`` (no design that meets the specs was found; the least-violation design is
        returned), ``"infeasible"`` (proven: no design of the structure in the box meets them),
        ``"time_limit"``, ``"interrupted"``.
    message : str
        What happened and what the user can change.
    report : CheckReport
        The checker's report on ``design``.
    references : dict
        Reference design name → CheckReport.
    rounds : list of dict
        One entry per exchange round.
    least_violation_db : float or None
        For ``not_found`` / ``infeasible``: the smallest largest violation found (dB, positive),
        as the checker measures it on the least-violation design.
    binding : list of dict
        For ``not_found`` / ``infeasible``: the specs, frequencies and members that bind.
    solve_seconds : float
    nlp : dict
        Size of the last NLP: ``variables``, ``constraints``, ``candidates``, ``ipopt_iterations``.
    at_box_limits : list of dict
        The tunables of ``design`` at a limit of their box (:func:`qftopt.spec.box.at_box_limits`):
        there the box, not the specs, decided the value.
    certificate : Certificate or None
        With ``certify``: the certifier's answer on ``design``.
    certification_rounds : list of dict
        With ``certify``: one entry per certification (design, objective, answer, bound,
        counterexample, boxes, seconds).
    """

    design: dict
    objective: float
    verified: bool
    stable: bool
    status: str
    message: str
    report: CheckReport
    references: dict
    rounds: list
    least_violation_db: float | None
    binding: list
    solve_seconds: float
    nlp: dict
    at_box_limits: list = field(default_factory=list)
    certificate: Any = None
    certification_rounds: list = field(default_factory=list)

    @property
    def verdict_level(self) -> str:
        """``"certified"``, ``"sampled"``, ``"design_frequencies"`` or ``"none"``
        (:attr:`qftopt.verify.check.CheckReport.verdict_level` of :attr:`report`)."""
        return self.report.verdict_level

    def __repr__(self) -> str:
        from qftopt.common.notebook import result_repr

        return result_repr(self)

    def _repr_html_(self) -> str:
        from qftopt.common.notebook import result_html

        return result_html(self)

    def to_dict(self) -> dict:
        """The JSON of ``qftopt solve``."""
        rep = self.report.to_dict()
        return {
            "design": self.design,
            "objective": self.objective,
            "verified": self.verified,
            "stable": self.stable,
            "status": self.status,
            "message": self.message,
            "least_violation_db": self.least_violation_db,
            "binding": self.binding,
            "rounds": self.rounds,
            "specs": rep["specs"],
            "stability": rep["stability"],
            "design_frequency_verdict": rep.get("design_frequency_verdict"),
            "verdict": rep.get("verdict"),
            "verdict_summary": rep.get("verdict_summary"),
            "verdict_level": rep.get("verdict_level"),
            "sampling": {"members_checked": rep.get("members_checked"), "random_members": rep.get("random_members"),
                         "seed": rep.get("seed")},
            "instability_search": rep.get("instability_search"),
            "evaluation": rep.get("evaluation"),
            "certificate": rep.get("certificate"),
            "certification_rounds": self.certification_rounds,
            "margins": rep.get("margins"),
            "reference_designs": {
                name: {"objective": r_obj, "verified": r.verified, "stable": r.stable,
                       "worst_margin_db": r.worst_margin_db}
                for name, (r, r_obj) in self.references.items()
            },
            "nlp": self.nlp,
            "solve_seconds": self.solve_seconds,
            "at_box_limits": self.at_box_limits,
        }


def why_not_verified(report: CheckReport, why: str) -> str:
    """What the checker found wrong, with numbers, and ``why`` the rounds stopped.

    Parameters
    ----------
    report : CheckReport
    why : str
        Why the rounds stopped, in words.

    Returns
    -------
    str
    """
    parts = []
    st = report.stability
    undecided = st.undecided_count
    if undecided:
        first = next(u for u in st.unstable_members if "undecided" in u)
        parts.append(f"closed-loop stability undecided from the data for {undecided} of {st.members_checked} "
                     f"members: {first['undecided']}")
    if not st.stable and st.unstable_count > undecided:
        where = (f"largest pole real part {st.max_real_pole:+.4g} 1/s" if np.isfinite(st.max_real_pole)
                 else "by the Nyquist count on loop.L")
        parts.append(f"{st.unstable_count - undecided} of {st.members_checked} members closed-loop unstable "
                     f"({where})")
    if not st.nyquist_agrees:
        hint = st.disagreements[0].get("hint") if st.disagreements else None
        parts.append(f"the Nyquist count is not an integer for {len(st.disagreements)}+ members ({hint})" if hint
                     else f"the argument-principle count disagrees with the poles for {len(st.disagreements)} members")
    for r in report.specs:
        if not r.met:
            parts.append(f"{r.name} fails by {r.worst_margin_db:+.3f} dB at {r.omega:.4g} rad/s{_where(r)}")
    found = "; ".join(parts) if parts else "the checker's verdict is not met"
    if undecided and len(parts) == 1 and st.unstable_count == undecided:
        return (f"undecided: every spec is met, but {parts[0]}; the data cannot say whether this design "
                "is stable")
    return f"not verified: {found}; {why}"


def _where(r) -> str:
    """Where a dense failure lies relative to the spec's design frequencies."""
    w = sorted(r.design_frequencies or [])
    if not w or r.omega in w:
        return ""
    below = [f for f in w if f < r.omega]
    above = [f for f in w if f > r.omega]
    if below and above:
        return f" (between the design frequencies {below[-1]:.4g} and {above[0]:.4g} rad/s)"
    return " (outside the design frequencies)"


def binding_specs(report: CheckReport) -> list:
    """The specs that fail by more than the tolerance, the worst first: spec, label, margin,
    frequency and member(s)."""
    out = []
    for r in sorted(report.specs, key=lambda r: r.worst_margin_db):
        if r.worst_margin_db < -report.tolerance_db:
            out.append({"spec": r.name, "label": r.label, "margin_db": r.worst_margin_db,
                        "omega": r.omega, "member": r.member, "member_low": r.member_low})
    return out


def no_design_message(least_db: float, sampled_db: float | None, converged: bool, rounds: int, proof) -> str:
    """Why no design was found (``not_found``) or none exists (``infeasible``, with a proof).

    Parameters
    ----------
    least_db : float
        The checker's largest violation on the least-violation design (dB).
    sampled_db : float or None
        The sampled problem's least violation (dB).
    converged : bool
        The checker found what the samples found.
    rounds : int
        Exchange rounds run.
    proof : Proof
        The infeasibility proof's outcome.

    Returns
    -------
    str
    """
    if converged or sampled_db is None:
        amount = (f"the least largest violation found is {least_db:.3f} dB (checker, on the "
                  "least-violation design)")
    else:
        amount = (f"the least largest violation found is between {max(sampled_db, 0.0):.3f} dB "
                  f"(the sampled problem's) and {least_db:.3f} dB (the checker's, on the least-violation "
                  f"design; the exchange stopped after {rounds} rounds before the two met)")
    if proof.proven:
        return (f"no design of this structure in the box meets every spec for every member, proven by "
                f"interval branch and bound over the tunable box on {proof.samples} sampled points "
                f"({proof.boxes} boxes): every design violates one of them by at least "
                f"{proof.least_violation_bound_db:.3g} dB; {amount}; relax the binding specs or give "
                "the controller more freedom")
    stopped = (f", stopped by its safety limit of {proof.max_seconds:g} s before its budget" if proof.timed_out
               else "")
    return (f"no design found that meets every spec for every member: {amount}; a local search, "
            f"not a proof that none exists (interval branch and bound on {proof.samples} sampled "
            f"points left {proof.open_boxes} of {proof.boxes + proof.open_boxes} boxes undecided{stopped}): "
            "relax the binding specs, give the controller more freedom, or add starts "
            "(solve.starts)")


def no_stabilizer_message(err, spec, screened: int | None, missed: int | None, members: int) -> tuple[list, str]:
    """The binding list and the message of a run that found no stabilizing design.

    Parameters
    ----------
    err : NoStabilizer
    spec : Spec
    screened : int or None
        Points of the box the global phase screened, when it ran.
    missed : int or None
        Fewest sampled members left with the wrong Nyquist count, when searched.
    members : int
        Sampled members.

    Returns
    -------
    binding : list of dict
    message : str
    """
    sset = err.stability
    if sset is not None:
        m = sset.fixed_unstable[0]
        member = sset.family.member(m, spec.uncertain)
        binding = [{"spec": "stability", "label": "closed-loop stability",
                    "condition": "no stabilizing controller in this structure", "margin_db": float("nan"),
                    "omega": float("nan"), "member": member, "member_low": None}]
        detail = (f"{len(sset.fixed_unstable)} sampled members have a closed-loop pole that no tunable moves "
                  f"at real part {sset.fixed_max_real[m]:+.4g} 1/s (a plant pole cancelled by the structure, "
                  "or a pole at the origin the specs' expressions keep)")
        return binding, ("no stabilizing controller in this structure: " + detail
                         + "; change the controller structure or its bounds")
    binding = [{"spec": "stability", "label": "closed-loop stability",
                "condition": "no stabilizing controller found", "margin_db": float("nan"),
                "omega": float("nan"), "member": None, "member_low": None}]
    where = f"{screened} screened points of the box and " if screened is not None else ""
    if missed:
        return binding, (f"no stabilizing controller found in this structure: over {where}a search of the "
                         f"Nyquist count of 1 + L from every start, the best design gives {members - missed} of "
                         f"{members} sampled members the required count ({missed} left with closed-loop "
                         "right-half-plane zeros); not a proof that none exists: change the controller structure "
                         "or its bounds, or add starts (solve.starts)")
    return binding, (f"no stabilizing controller found: over {where}a stability-degree maximization from "
                     f"every start, the best degree reached is {err.degree:+.4g} 1/s (some closed-loop pole "
                     f"at real part {-err.degree:+.4g} 1/s); not a proof that none exists: change the "
                     "controller structure or its bounds, or add starts (solve.starts)")
