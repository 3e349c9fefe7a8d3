"""The certifier's answer on one design and its parts, as typed data.

:class:`Certificate` holds one :class:`SpecCertificate` per spec, a :class:`StabilityCertificate`
with one :class:`LoopCertificate` per closed loop and scenario, and at most one
:class:`Counterexample`. Each part's ``to_dict`` is its entry of the JSON report, and each part
can be read by those keys as well (``cert.specs["disturbance"]["status"]``), as the JSON reads.

What a certificate proved is said by :meth:`Certificate.describe` (the verdict line of every
view), and the one rule that withdraws a certificate is :meth:`Certificate.withdraw_if_contradicted`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from qftopt.common.verdicts import Status


def finite_or_none(x) -> float | None:
    """``x`` as a float, or ``None`` where it is not a finite number (as the JSON reports it)."""
    return None if x is None or not math.isfinite(x) else float(x)


def format_db(x) -> str:
    """A margin in dB for the text report (``+0.062``), ``none`` where it is not finite."""
    return "none" if x is None or not math.isfinite(x) else f"{x:+.3f}"


class _ReadByKey:
    """Read a part by the keys of its JSON entry, ``to_dict()`` (``part["status"]``,
    ``part.get("reason")``)."""

    def __getitem__(self, key: str):
        return self.to_dict()[key]

    def get(self, key: str, default=None):
        """The JSON entry's ``key``, or ``default`` where the entry has none."""
        return self.to_dict().get(key, default)


@dataclass(frozen=True)
class OpenBoxes(_ReadByKey):
    """What a search left undecided.

    Attributes
    ----------
    boxes : int
        Boxes still open.
    volume_fraction : float
        Their share of the parameter × frequency volume.
    omega : list of float or None
        The frequency span of the open boxes ``[lo, hi]`` (rad/s); ``None`` when none is open.
    path_boxes : int or None
        For a delayed loop, the open boxes on the nominal member's delay path (``None``
        otherwise).
    """

    boxes: int
    volume_fraction: float
    omega: list | None
    path_boxes: int | None = None

    def to_dict(self) -> dict:
        """``boxes``, ``volume_fraction``, ``omega`` (and ``path_boxes`` for a delayed loop)."""
        out = {"boxes": self.boxes, "volume_fraction": self.volume_fraction, "omega": self.omega}
        if self.path_boxes is not None:
            out["path_boxes"] = self.path_boxes
        return out


NOTHING_OPEN = OpenBoxes(0, 0.0, None)
"""Every box decided."""


@dataclass
class SpecCertificate(_ReadByKey):
    """One spec's part of a certificate.

    Attributes
    ----------
    status : Status
    lower_bound_db : float or None
        The proven lower bound of the spec's worst margin (dB); ``None`` when none is finite.
    worst_evaluated_db : float or None
        The smallest margin evaluated at a member, an upper bound of the worst (dB).
    boxes : int
    left : OpenBoxes or None
        For an undecided spec whose search ran out of budget: what is still open.
    reason : str
        Why the spec cannot be certified (measured data), or ``""``.
    """

    status: Status
    lower_bound_db: float | None
    worst_evaluated_db: float | None
    boxes: int
    left: OpenBoxes | None = None
    reason: str = ""

    def to_dict(self) -> dict:
        """The spec's entry of ``certificate.specs``."""
        out = {"status": str(self.status), "lower_bound_db": self.lower_bound_db,
               "worst_evaluated_db": self.worst_evaluated_db, "boxes": self.boxes}
        if self.left is not None:
            out["left"] = self.left.to_dict()
        if self.reason:
            out["reason"] = self.reason
        return out


@dataclass
class LoopCertificate(_ReadByKey):
    """One closed loop's robust stability on one scenario.

    Attributes
    ----------
    status : Status
    boxes : int
    root_bound : float or None
        Every characteristic root (with ``Re s ≥ 0`` for a delayed loop) has ``|s|`` below it
        (rad/s); ``None`` when the search did not get that far.
    reason : str
        How it was decided, or why it could not be, or ``""``.
    left : OpenBoxes or None
        For a search that ran out of budget: what is still open.
    """

    status: Status
    boxes: int
    root_bound: float | None = None
    reason: str = ""
    left: OpenBoxes | None = None

    def to_dict(self) -> dict:
        """The loop's entry of ``certificate.stability.loops``."""
        out = {"status": str(self.status), "boxes": self.boxes, "root_bound": self.root_bound}
        if self.reason:
            out["reason"] = self.reason
        if self.left is not None:
            out["left"] = self.left.to_dict()
        return out


@dataclass
class StabilityCertificate(_ReadByKey):
    """Robust stability of every closed loop.

    Attributes
    ----------
    status : Status
        ``counterexample`` if a loop has a confirmed unstable member, ``certified`` if every
        loop is certified (or there is none), else ``undecided``.
    loops : dict
        Label (the closed loop and its scenario) → :class:`LoopCertificate`.
    """

    status: Status
    loops: dict = field(default_factory=dict)

    @classmethod
    def of(cls, loops: dict) -> "StabilityCertificate":
        """The loops' answer together."""
        statuses = [v.status for v in loops.values()]
        if Status.COUNTEREXAMPLE in statuses:
            status = Status.COUNTEREXAMPLE
        elif all(s is Status.CERTIFIED for s in statuses):
            status = Status.CERTIFIED
        else:
            status = Status.UNDECIDED
        return cls(status, loops)

    def to_dict(self) -> dict:
        """``status`` and ``loops``."""
        return {"status": str(self.status), "loops": {k: v.to_dict() for k, v in self.loops.items()}}


@dataclass
class Member(_ReadByKey):
    """A member of the family: its scenario and uncertain parameters.

    Attributes
    ----------
    scenario : str
    parameters : dict
        Uncertain parameter → value (SI units).
    """

    scenario: str
    parameters: dict

    def to_dict(self) -> dict:
        """``scenario`` and ``parameters``."""
        return {"scenario": self.scenario, "parameters": dict(self.parameters)}


@dataclass
class Counterexample(_ReadByKey):
    """A member (and a frequency) where a spec fails, or an unstable member, re-checked by the
    sampled checker's own numpy evaluation.

    Attributes
    ----------
    parameters : dict
        Uncertain parameter → value.
    scenario : str
    omega : float
        The frequency (rad/s): where the margin fails, or near the unstable pole's imaginary part.
    spec : str or None
        The failing spec (a margin counterexample).
    margin_db : float or None
        Its margin there, by the checker's numpy path (dB).
    low_member : Member or None
        For a spread, the member whose response is the low one.
    function : str or None
        The closed loop (an unstable member).
    pole_real : float or None
        The rightmost exact closed-loop pole's real part (1/s); ``None`` where the exact poles
        could not be computed.
    pole_real_certifier : float or None
        The certifier's own value of it (a proven lower bound for a delayed loop).
    """

    parameters: dict
    scenario: str
    omega: float
    spec: str | None = None
    margin_db: float | None = None
    low_member: Member | None = None
    function: str | None = None
    pole_real: float | None = None
    pole_real_certifier: float | None = None

    def to_dict(self) -> dict:
        """The JSON ``counterexample``: a margin's (``spec``, ``margin_db``) or an unstable
        member's (``function``, ``pole_real``, ``pole_real_certifier``)."""
        if self.spec is not None:
            out = {"spec": self.spec, "parameters": dict(self.parameters), "scenario": self.scenario,
                   "omega": self.omega, "margin_db": self.margin_db, "pole_real": self.pole_real}
            if self.low_member is not None:
                out["low_member"] = self.low_member.to_dict()
            return out
        return {"function": self.function, "parameters": dict(self.parameters), "scenario": self.scenario,
                "omega": self.omega, "margin_db": None, "pole_real": self.pole_real,
                "pole_real_certifier": self.pole_real_certifier}

    def describe(self) -> str:
        """What fails, in words."""
        if self.margin_db is not None:
            m = self.margin_db
            text = f"{m:+.3f}" if abs(m) >= 5e-4 or m == 0 else f"{m:+.1e}"  # a miss of a few nano-dB shows
            return f"{self.spec} {text} dB at {self.omega:.6g} rad/s"
        if self.pole_real is None:
            return "an unstable member (its exact poles could not be computed)"
        return f"an unstable member, closed-loop pole real part {self.pole_real:+.4g} 1/s"


@dataclass
class Certificate:
    """The certifier's answer on one design.

    Attributes
    ----------
    status : Status
        ``certified``: every spec's proven worst margin is ≥ the floor (``−tolerance``, or 0
        when ``strict``) and every member is stable, over the whole box and frequency range;
        ``counterexample``: a member (and frequency) fails, re-checked; ``undecided``: the
        budget ran out first (or a part cannot be certified, see ``notes``).
    worst_margin_lower_bound_db : float
        The smallest proven lower bound over the specs, dB.
    specs : dict
        Spec name → :class:`SpecCertificate`.
    stability : StabilityCertificate
    counterexample : Counterexample or None
    boxes : int
    seconds : float
    undecided_fraction : float
        Of the undecided searches, the largest fraction of their parameter × frequency volume
        still open (0 when decided).
    tolerance_db : float
    executor : str
    notes : list of str
    strict : bool
        The claim is every margin ≥ 0 (``--strict``, ``certify.strict``), not ≥ −tolerance.
    """

    status: Status
    worst_margin_lower_bound_db: float
    specs: dict
    stability: StabilityCertificate
    counterexample: Counterexample | None
    boxes: int
    seconds: float
    undecided_fraction: float
    tolerance_db: float
    executor: str = "serial"
    notes: list = field(default_factory=list)
    strict: bool = False
    state: Any = field(default=None, repr=False, compare=False)
    """An undecided answer's searches, to go on with (``certify(..., resume=...)``); not part of
    the report."""

    @property
    def floor_db(self) -> float:
        """The margin every spec is proven to reach when certified: 0 when strict, else
        ``−tolerance_db``."""
        return 0.0 if self.strict else -self.tolerance_db

    def _claim(self) -> str:
        floor = "0 dB" if self.floor_db == 0 else f"−{-self.floor_db:.3f} dB"
        return f"every margin ≥ {floor} ({'strict' if self.strict else 'tolerance'})"

    def describe(self) -> str:
        """The verdict line: what was proven (or what fails, or what is open).

        ``CERTIFIED: every margin ≥ −0.010 dB (tolerance), stable``; with ``strict``
        ``CERTIFIED: every margin ≥ 0 dB (strict), stable``; ``COUNTEREXAMPLE: …`` with what
        fails; ``UNDECIDED: …`` with the bound proven so far.
        """
        stable = "stable" if self.stability.status is Status.CERTIFIED else "stability not proven"
        if self.status is Status.CERTIFIED:
            return f"CERTIFIED: {self._claim()}, stable"
        if self.status is Status.COUNTEREXAMPLE:
            what = self.counterexample.describe() if self.counterexample is not None else "a failing member"
            return f"COUNTEREXAMPLE: {what}, against {self._claim()}"
        lb = self.worst_margin_lower_bound_db
        if lb is not None and math.isfinite(lb) and lb >= self.floor_db:
            margins = self._claim()
        elif lb is not None and math.isfinite(lb):
            margins = f"every margin ≥ {lb:+.3f} dB proven, not yet {self._claim()}"
        else:
            margins = f"no finite margin bound proven, {self._claim()} asked"
        return f"UNDECIDED: {margins}, {stable}"

    def withdraw_if_contradicted(self, report) -> "Certificate":
        """The one rule that withdraws a certificate: *certified* where the sampled checker
        found a failing member contradicts itself (it cannot happen when the enclosures are
        right, as every sampled member lies in the box), so it is reported *undecided* with a
        note.

        Parameters
        ----------
        report : CheckReport
            The sampled checker's verdict on the same design.

        Returns
        -------
        Certificate
            This certificate (changed in place).
        """
        if self.status is Status.CERTIFIED and not report.verified:
            self.status = Status.UNDECIDED
            self.notes.append("the sampled checker found a failing member: the certificate is withdrawn")
        return self

    def needs_room(self) -> list:
        """The specs that more margin in the design could prove: undecided ones (with no reason
        that rules the proof out) whose bound is below the floor, and, when ``strict``, those
        whose counterexample fails only the strict claim (its margin is within the tolerance).

        Returns
        -------
        list of str
            Spec names; empty when a closed loop has an unstable member, or when a spec fails
            beyond the tolerance (its counterexample has to enter the design instead).
        """
        if self.stability.status is Status.COUNTEREXAMPLE:
            return []
        if self.status is Status.UNDECIDED:
            return [name for name, s in self.specs.items() if s.status is Status.UNDECIDED and not s.reason
                    and (s.lower_bound_db is None or s.lower_bound_db < self.floor_db)]
        cx = self.counterexample
        if self.status is Status.COUNTEREXAMPLE and self.strict and cx is not None and cx.margin_db is not None \
                and cx.margin_db >= -self.tolerance_db:
            return [name for name, s in self.specs.items() if s.status is Status.COUNTEREXAMPLE]
        return []

    def to_dict(self) -> dict:
        """Plain data (the ``certificate`` of the JSON report)."""
        return {
            "status": str(self.status),
            "verdict": self.describe(),
            "worst_margin_lower_bound_db": finite_or_none(self.worst_margin_lower_bound_db),
            "specs": {name: s.to_dict() for name, s in self.specs.items()},
            "stability": self.stability.to_dict(),
            "counterexample": None if self.counterexample is None else self.counterexample.to_dict(),
            "boxes": self.boxes,
            "seconds": self.seconds,
            "undecided_fraction": self.undecided_fraction,
            "tolerance_db": self.tolerance_db,
            "strict": self.strict,
            "executor": self.executor,
            "notes": list(self.notes),
        }

    def lines(self) -> list:
        """The text report: one line per spec, one for stability, one for the answer."""
        out = []
        for name, s in self.specs.items():
            lb = "none" if s.lower_bound_db is None else f"{s.lower_bound_db:+.3f} dB"
            ev = "" if s.worst_evaluated_db is None else f" (worst evaluated {s.worst_evaluated_db:+.3f} dB)"
            extra = ""
            if s.status is Status.UNDECIDED and s.left is not None:
                left = s.left
                span = "" if left.omega is None else f", {left.omega[0]:.4g}–{left.omega[1]:.4g} rad/s"
                extra = f"; {left.boxes} boxes open, {left.volume_fraction:.2e} of the volume{span}"
            if s.reason:
                extra += f"; {s.reason}"
            out.append(f"  certify {name:<22} {str(s.status):<15} proven worst margin ≥ {lb}{ev}{extra}")
        st = self.stability
        detail = "; ".join(f"{k}: {v.status}" + (f" ({v.reason})" if v.reason else "") for k, v in st.loops.items())
        out.append(f"  certify {'stability':<22} {str(st.status):<15} every scenario's whole box (zero exclusion on "
                   f"the jω axis, or Liénard–Chipart)" + (f" — {detail}" if detail else ""))
        cx = self.counterexample
        if cx is not None:
            who = ", ".join(f"{k}={v:.6g}" for k, v in cx.parameters.items())
            what = (f"margin {cx.margin_db:+.3f} dB at {cx.omega:.6g} rad/s" if cx.margin_db is not None
                    else f"closed-loop pole real part {cx.pole_real:+.4g} 1/s near {cx.omega:.4g} rad/s")
            out.append(f"  counterexample ({cx.spec or cx.function}): {cx.scenario or '-'} {who}: {what}")
        for note in self.notes:
            out.append(f"  certify note: {note}")
        out.append(f"  certificate: {self.describe()} (proven worst margin ≥ "
                   f"{format_db(self.worst_margin_lower_bound_db)} dB; {self.boxes} boxes, {self.seconds:.1f} s, "
                   f"executor {self.executor})")
        return out
