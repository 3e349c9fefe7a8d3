"""QFT bounds B(ω) on the nominal outer loop in the Nichols plane.

The controller ``C`` (``views.controller``) is shaped on the nominal loop ``L0 = C·Pe_nom``
with the equivalent plant ``Pe = plant/(1 + inner_loop)`` (an inner loop, if the views name
one, closed first). Every closed-loop function a spec constrains is first order in ``C``;
with ``C = L0/Pe_nom`` it is a bilinear (Möbius) function of ``L0`` for each member ``m``::

    f_m(L0) = (a_m + b_m·L0) / (c_m + d_m·L0)

For example ``T = C·Pe/(1 + C·Pe)`` gives ``a = 0, b = Pe_m/Pe_nom, c = 1, d = b``; in
``specs/paper.yaml`` (``C = Gc``, plant ``G1·G2``, inner loop ``L_I``) the disturbance function
``TD = [Gd/(1+L_I)] / (1 + Gc·Pe)`` gives ``a = Gd/(1+L_I), b = 0, c = 1, d = Pe_m/Pe_nom``.
The coefficients are not derived by hand here but measured: the spec expression is evaluated
with ``Gc`` replaced by three values and the Möbius map through them is solved for (checked
at a fourth value), so any spec bilinear in the controller works.

At a phase ``φ`` and a loop magnitude ``r`` an ``upper`` spec ``|f_m| ≤ W`` holds iff::

    (|b|² − W²|d|²) r² + 2·Re[(a̅·b − W²·c̅·d)·e^{jφ}] r + |a|² − W²|c|² ≤ 0

a quadratic inequality per member (``lower``: ≥ 0). The allowed magnitudes are found exactly
from the roots. A ``spread`` spec couples members; its boundary is found by a bracketed
(bisection) root search on a magnitude grid. Either way the allowed set at each phase is a
list of magnitude intervals, open above or below or both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qftopt.spec import members as mem
from qftopt.errors import SpecError
from qftopt.spec.members import Family
from qftopt.evaluate.response import allowed_db
from qftopt.kinds import kind_of
from qftopt.spec.format import Spec
from qftopt.views.settings import ViewSettings, equivalent_plant, evaluate_with, nominal_loop, resolve

_SAMPLES = np.array([0.25 + 0.0j, 2.0j, -4.0 + 1.0j])
_PROBE = 1.5 - 0.5j


@dataclass
class Template:
    """The template at the design frequencies: Möbius coefficients of every spec.

    Attributes
    ----------
    omega : numpy.ndarray
        Design frequencies, rad/s, shape ``(k,)``.
    family : Family
        The template members.
    pe_nom : numpy.ndarray
        Nominal equivalent plant at ``omega``.
    coeffs : list
        Per spec: ``(a, b, c, d)`` complex arrays of shape ``(members, k)``.
    level : list
        Per spec: the allowed level of its kind in dB (``20log|W|``, or the allowed spread),
        shape ``(k,)``.
    """

    omega: np.ndarray
    family: Family
    pe_nom: np.ndarray
    coeffs: list
    level: list
    spec: Spec = field(repr=False, default=None)


def _mobius(f: np.ndarray) -> tuple:
    """Möbius coefficients through ``f`` at the sample loops; ``f`` has shape (3, n, k)."""
    n, k = f.shape[1:]
    rows = np.empty((n, k, 3, 4), dtype=complex)
    for i, L in enumerate(_SAMPLES):
        rows[:, :, i] = np.stack([np.ones_like(f[i]), L * np.ones_like(f[i]), -f[i], -f[i] * L], axis=-1)
    scale = np.max(np.abs(rows), axis=(-1, -2), keepdims=True)
    _, _, vh = np.linalg.svd(rows / scale)
    v = np.conj(vh[..., -1, :])
    return v[..., 0], v[..., 1], v[..., 2], v[..., 3]


def template(spec: Spec, design: dict, settings: ViewSettings | None = None,
             family: Family | None = None) -> Template:
    """Measure the Möbius coefficients of every spec at the design frequencies.

    Parameters
    ----------
    spec : Spec
    design : dict
        Tunable values (the inner loop depends on them, not only the controller).
    settings : ViewSettings, optional
    family : Family, optional
        Template members (default: the design members plus ``settings.template_random``).

    Raises
    ------
    SpecError
        If a spec's expression is not bilinear in the controller block.
    """
    st = resolve(spec, settings)
    design = spec.validate_design(design)
    if family is None:
        family = mem.design_members(spec)
        rnd = mem.random_members(spec, st.template_random, st.seed)
        if rnd is not None:
            family = mem.concat([family, rnd])
    omega = np.asarray(st.design_frequencies, dtype=float)
    pe_nom = equivalent_plant(spec, mem.nominal(spec), design, st, omega)[0]
    coeffs, level = [], []
    for i, item in enumerate(spec.specs):
        vals = []
        for L in list(_SAMPLES) + [_PROBE]:
            with np.errstate(all="ignore"):
                gc = (L / pe_nom)[None, :]
            vals.append(evaluate_with(spec, family, design, {"f": item.expr}, omega, {st.controller: gc})["f"])
        a, b, c, d = _mobius(np.array(vals[:3]))
        pred = (a + b * _PROBE) / (c + d * _PROBE)
        err = np.abs(pred - vals[3]) / (1.0 + np.abs(vals[3]))
        if not np.all(np.isfinite(err)) or err.max() > 1e-6:
            raise SpecError(f"{item.expr_name} is not a bilinear function of the controller {st.controller!r} "
                            "(QFT bounds need f = (a + b·Gc)/(c + d·Gc))", f"specs[{i}].expr", file=spec.file)
        coeffs.append((a, b, c, d))
        level.append(allowed_db(spec, item, omega))
    return Template(omega, family, pe_nom, coeffs, level, spec)


def margins(tpl: Template, k: int, j: int, loop) -> np.ndarray:
    """Worst margin over the template of spec ``k`` at design frequency ``j`` (brute force).

    Parameters
    ----------
    loop : complex array
        Nominal-loop values ``L0``, any shape.

    Returns
    -------
    numpy.ndarray
        Margins in dB (positive: the spec holds for every member), the shape of ``loop``.
    """
    loop = np.asarray(loop, dtype=complex)
    a, b, c, d = (x[:, j].reshape((-1,) + (1,) * loop.ndim) for x in tpl.coeffs[k])
    item = tpl.spec.specs[k]
    with np.errstate(all="ignore"):  # the logarithm after the extreme member: it is monotonic
        f = np.abs((a + b * loop) / (c + d * loop))
        fmax, fmin = 20 * np.log10(np.max(f, axis=0)), 20 * np.log10(np.min(f, axis=0))
        return kind_of(item).worst(tpl.level[k][j], fmax, fmin, None, None)[0]


@dataclass
class Bound:
    """The allowed nominal-loop magnitudes at each phase, for one spec (or all) at one ω.

    Attributes
    ----------
    name : str
        Spec name, or ``"intersection"``.
    omega : float
        rad/s.
    phase_deg : numpy.ndarray
        Phase grid, degrees, −360…0.
    intervals : list
        Per phase, a list of allowed ``(low_db, high_db)`` magnitude intervals (``±inf`` when
        open). An empty list: no magnitude is allowed at that phase.
    applies : bool
        False if ω lies outside the spec's frequency range (then everything is allowed).
    """

    name: str
    omega: float
    phase_deg: np.ndarray
    intervals: list
    applies: bool = True

    def allowed(self, phase_deg, mag_db) -> np.ndarray:
        """Whether points of the Nichols plane are allowed (phase wrapped, nearest grid phase)."""
        ph, m = np.broadcast_arrays(np.asarray(phase_deg, dtype=float), np.asarray(mag_db, dtype=float))
        wrapped = -np.mod(-ph, 360.0)  # in (-360, 0]
        idx = np.abs(self.phase_deg[:, None] - wrapped.ravel()[None, :]).argmin(axis=0)
        out = [any(lo <= mm <= hi for lo, hi in self.intervals[i]) for i, mm in zip(idx, m.ravel())]
        return np.array(out, dtype=bool).reshape(ph.shape)

    def distance_db(self, mag_db: np.ndarray) -> np.ndarray:
        """Signed magnitude distance to the bound, dB, positive where allowed; shape (phases, mags)."""
        mag_db = np.asarray(mag_db, dtype=float)
        out = np.full((len(self.phase_deg), len(mag_db)), -np.inf)
        for i, iv in enumerate(self.intervals):
            if not iv:
                out[i] = -1e3
                continue
            for lo, hi in iv:
                out[i] = np.maximum(out[i], np.minimum(mag_db - lo, hi - mag_db))
        return np.clip(out, -1e3, 1e3)


def _segments(margin_fn, phase_deg: np.ndarray, edges: np.ndarray, members: int = 1) -> list:
    """Allowed intervals per phase from candidate boundary magnitudes.

    Parameters
    ----------
    margin_fn : callable
        Nominal-loop values (phases, n) → margins in dB, same shape.
    phase_deg : numpy.ndarray
    edges : numpy.ndarray
        Candidate boundary magnitudes, dB, one row per phase (non-finite entries are none).
    members : int
        Template members behind one margin value (sets the evaluation's chunk size).

    Returns
    -------
    list
        Per phase, the allowed ``(low_db, high_db)`` intervals. Between consecutive distinct
        edges (and 20 dB beyond the outer ones) one loop value decides its segment; the phases
        are evaluated together, in blocks of at most :data:`_CHUNK` member × value pairs.
    """
    e = np.sort(np.where(np.isfinite(edges), edges, np.nan), axis=1)
    if e.shape[1] > 1:  # distinct values per row, ascending, then nan (np.unique row by row)
        e[:, 1:][e[:, 1:] == e[:, :-1]] = np.nan
        e = np.sort(e, axis=1)
    n = np.sum(np.isfinite(e), axis=1)
    rows, width = len(n), int(n.max(initial=0)) + 1
    pts = np.full((rows, width + 1), np.nan)  # segment s of row i: pts[i, s] .. pts[i, s + 1]
    pts[:, 0] = -np.inf
    pts[:, 1:width] = e[:, :width - 1]
    pts[np.arange(rows), n + 1] = np.inf
    mids = np.full((rows, width), np.nan)
    mids[:, 0] = np.where(n > 0, e[:, 0] - 20.0, 0.0) if e.shape[1] else 0.0
    if width > 2:
        mids[:, 1:width - 1] = (e[:, 1:width - 1] + e[:, :width - 2]) / 2
    top = n > 0
    mids[np.nonzero(top)[0], n[top]] = e[top, n[top] - 1] + 20.0
    with np.errstate(invalid="ignore"):
        loop = 10 ** (mids / 20) * np.exp(1j * np.radians(phase_deg))[:, None]
    # rows in order of their number of edges, a block at a time (little padding, bounded memory)
    ok = np.zeros((rows, width), dtype=bool)
    order = np.argsort(n, kind="stable")
    i = 0
    while i < rows:
        j = i + 1
        while j < rows and (j + 1 - i) * (int(n[order[j]]) + 1) * members <= _CHUNK:
            j += 1
        block = order[i:j]
        w = int(n[block[-1]]) + 1
        ok[block, :w] = margin_fn(loop[block, :w]) >= 0
        i = j
    ok &= np.arange(width)[None, :] <= n[:, None]
    # runs of allowed segments: (row, first segment) and (row, last segment) pair up in order
    pad = np.zeros((rows, 1), dtype=bool)
    starts = ok & ~np.hstack([pad, ok[:, :-1]])
    ends = ok & ~np.hstack([ok[:, 1:], pad])
    r0, c0 = np.nonzero(starts)
    _, c1 = np.nonzero(ends)
    lo, hi = pts[r0, c0].tolist(), pts[r0, c1 + 1].tolist()
    out = [[] for _ in range(rows)]
    for r, a, b in zip(r0.tolist(), lo, hi):
        out[r].append((a, b))
    return out


_CHUNK = 1 << 18
"""Most template-member × loop-value pairs one margin evaluation holds (4 MiB of complex values)."""


def _by_rows(margin_fn, loop: np.ndarray, members: int) -> np.ndarray:
    """``margin_fn(loop)`` for a 2-D ``loop``, evaluated a block of rows at a time so that no
    block holds more than :data:`_CHUNK` member × value pairs."""
    step = max(1, _CHUNK // max(1, members * loop.shape[1]))
    if step >= loop.shape[0]:
        return margin_fn(loop)
    return np.vstack([margin_fn(loop[i:i + step]) for i in range(0, loop.shape[0], step)])


def _quadratic_edges(tpl: Template, k: int, j: int, phase: np.ndarray) -> np.ndarray:
    """Magnitudes (dB) where some member's quadratic changes sign: one row per phase (nan: none)."""
    a, b, c, d = (x[:, j][:, None] for x in tpl.coeffs[k])
    w2 = 10.0 ** (tpl.level[k][j] / 10.0)  # |W|²
    e = np.exp(1j * np.radians(phase))[None, :]
    qa = np.abs(b) ** 2 - w2 * np.abs(d) ** 2 + 0 * e.real
    qb = 2 * np.real((np.conj(a) * b - w2 * np.conj(c) * d) * e)
    qc = np.abs(a) ** 2 - w2 * np.abs(c) ** 2 + 0 * e.real
    disc = qb ** 2 - 4 * qa * qc
    with np.errstate(all="ignore"):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        q = -0.5 * (qb + np.copysign(sq, qb))  # stable roots: q/qa and qc/q
        r1 = np.where(np.abs(qa) > 1e-14 * (np.abs(qb) + np.abs(qc)), q / qa, -qc / qb)
        r2 = qc / q
        roots = np.concatenate([r1, r2], axis=0)
        roots_db = np.where(roots > 0, 20 * np.log10(np.abs(roots)), np.nan)
    return roots_db.T


def _spread_edges(tpl: Template, k: int, j: int, phase: np.ndarray, mag_range: tuple) -> np.ndarray:
    """Magnitudes (dB) where the spread margin changes sign (grid + bisection): one row per phase,
    padded with nan."""
    grid = np.arange(mag_range[0], mag_range[1] + 0.5, 0.5)
    e = np.exp(1j * np.radians(phase))[:, None]
    m = _by_rows(lambda loop: margins(tpl, k, j, loop), 10 ** (grid[None, :] / 20) * e, len(tpl.family))
    sign = m >= 0
    pi, gi = np.where(sign[:, 1:] != sign[:, :-1])
    lo, hi = grid[gi], grid[gi + 1]
    ok_lo = sign[pi, gi]
    ph = e[pi, 0]
    for _ in range(40):
        mid = (lo + hi) / 2
        ok = margins(tpl, k, j, 10 ** (mid / 20) * ph) >= 0
        same = ok == ok_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    counts = np.bincount(pi, minlength=len(phase))
    edges = np.full((len(phase), int(counts.max(initial=0))), np.nan)
    slot = np.arange(len(pi)) - np.repeat(np.cumsum(counts) - counts, counts)  # pi is sorted
    edges[pi, slot] = (lo + hi) / 2
    return edges


@dataclass
class Bounds:
    """QFT bounds at every design frequency.

    Attributes
    ----------
    omega : numpy.ndarray
        rad/s.
    phase_deg : numpy.ndarray
    per_spec : dict
        Spec name → list of :class:`Bound`, one per frequency.
    intersection : list of Bound
    template : Template
    """

    omega: np.ndarray
    phase_deg: np.ndarray
    per_spec: dict
    intersection: list
    template: Template = field(repr=False)

    def loop_margins(self, spec: Spec, design: dict, settings: ViewSettings | None = None) -> dict:
        """Worst margin (dB) of each spec at each design frequency for the design's own nominal
        loop, evaluated exactly on the template: spec name → array over ``omega``."""
        st = resolve(spec, settings)
        L = nominal_loop(spec, spec.validate_design(design), st, self.omega)
        return {it.name: np.array([float(margins(self.template, k, j, L[j])) if _in_range(it, w) else np.nan
                                   for j, w in enumerate(self.omega)])
                for k, it in enumerate(spec.specs)}


def _in_range(item, w: float) -> bool:
    return item.omega.min * (1 - 1e-12) <= w <= item.omega.max * (1 + 1e-12)


def _intersect(a: list, b: list) -> list:
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo < hi:
                out.append((lo, hi))
    return sorted(out)


def compute_bounds(spec: Spec, design: dict, settings: ViewSettings | None = None,
                   family: Family | None = None) -> Bounds:
    """QFT bounds of every spec and their intersection at the design frequencies.

    Parameters
    ----------
    spec : Spec
    design : dict
        Tunable values; the inner loop (e.g. ``K_PL``, ``tau_HP``) shapes the bounds.
    settings : ViewSettings, optional
    family : Family, optional
        Template members (default: the design members).

    Returns
    -------
    Bounds
    """
    st = resolve(spec, settings)
    tpl = template(spec, design, st, family)
    phase = np.arange(-360.0, 0.0 + 1e-9, st.phase_step_deg)
    per_spec: dict = {it.name: [] for it in spec.specs}
    inter = []
    for j, w in enumerate(tpl.omega):
        combined = [[(-np.inf, np.inf)] for _ in phase]
        for k, item in enumerate(spec.specs):
            if not _in_range(item, w):
                per_spec[item.name].append(Bound(item.name, float(w), phase, [[(-np.inf, np.inf)] for _ in phase],
                                                 applies=False))
                continue
            if kind_of(item).responses == 2:  # members coupled: no closed form per member
                edges = _spread_edges(tpl, k, j, phase, st.magnitude_range_db)
            else:
                edges = _quadratic_edges(tpl, k, j, phase)

            def fn(loop, k=k):
                return margins(tpl, k, j, loop)

            iv = _segments(fn, phase, edges, len(tpl.family))
            per_spec[item.name].append(Bound(item.name, float(w), phase, iv))
            combined = [_intersect(x, y) for x, y in zip(combined, iv)]
        inter.append(Bound("intersection", float(w), phase, combined))
    return Bounds(tpl.omega, phase, per_spec, inter, tpl)
