"""Prefilter synthesis after the loop: fit F(s) so that |T_L| ≤ |F·T| ≤ |T_U| for every member.

QFT shapes the loop against the tracking *spread* first; the prefilter then places the band
of ``|T|`` between the tracking bounds. With ``Tmax(ω)``, ``Tmin(ω)`` the largest and
smallest ``20·log10|T|`` over the members, the worst absolute-tracking margin of ``F`` is::

    min over ω of min( 20log|T_U| − 20log|F| − Tmax ,  20log|F| + Tmin − 20log|T_L| )

which :func:`fit_prefilter` maximizes (an epigraph problem solved with SLSQP from several
starts). The structure is ``F(s) = k·Π(s + z_i)/Π(s + p_j)`` with ``F(0) = 1`` (so
``k = Πp/Πz``), parametrized by ``log z`` and ``log p`` for positivity; the default is
``k(s + z)/((s + p1)(s + p2))``, one zero and two poles.

:func:`verify_absolute_tracking` hands the fitted ``F`` to the independent checker, as two
extra specs ``F·T ≤ T_U`` and ``F·T ≥ T_L`` over the tracking range.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from qftopt.spec import members as mem
from qftopt.spec.members import Family
from qftopt.evaluate.response import bound_response, db, frequency_response
from qftopt.spec.format import Spec, load_spec, log_grid
from qftopt.views.settings import ViewSettings, resolve

@dataclass
class Prefilter:
    """``F(s) = k·Π(s + z_i)/Π(s + p_j)``.

    Attributes
    ----------
    k : float
    zeros, poles : tuple of float
        Corner frequencies (rad/s) of the factors ``(s + z)``; negatives of the roots.
    margin_db : float
        Worst absolute-tracking margin over the fit members and grid, dB (nan if unknown).
    omega_worst : float
        Where, rad/s.
    """

    k: float
    zeros: tuple
    poles: tuple
    margin_db: float = float("nan")
    omega_worst: float = float("nan")

    @property
    def num(self) -> list:
        """Numerator coefficients, highest power first."""
        return [float(c) for c in self.k * np.atleast_1d(np.poly(-np.asarray(self.zeros, dtype=float)))]

    @property
    def den(self) -> list:
        """Denominator coefficients, highest power first."""
        return [float(c) for c in np.atleast_1d(np.poly(-np.asarray(self.poles, dtype=float)))]

    def __call__(self, s) -> np.ndarray:
        """Evaluate at complex points ``s``."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def text(self) -> str:
        """``8.6(s + 5.8)/((s + 2.5)(s + 20))``-style text."""
        z = "".join(f"(s + {v:.4g})" for v in self.zeros) or "1"
        p = "".join(f"(s + {v:.4g})" for v in self.poles) or "1"
        return f"{self.k:.4g}·{z}/({p})"

    def to_dict(self) -> dict:
        """Plain data for JSON: ``num``, ``den`` (highest power first), factors and margin."""
        return {"num": self.num, "den": self.den, "k": self.k, "zeros": list(self.zeros),
                "poles": list(self.poles), "margin_db": self.margin_db, "omega_worst": self.omega_worst}


def checker_members(spec: Spec) -> Family:
    """The checker's member set: design members plus its seeded random members."""
    parts = [mem.design_members(spec)]
    rnd = mem.random_members(spec, spec.check.random_members, spec.check.seed)
    if rnd is not None:
        parts.append(rnd)
    return mem.concat(parts)


def tracking_data(spec: Spec, design: dict, settings: ViewSettings | None = None,
                  family: Family | None = None, points_per_decade: int | None = None) -> dict:
    """``|T|`` extremes over members and the tracking bounds on the tracking range.

    Returns
    -------
    dict
        ``omega`` (rad/s), ``tmax_db``, ``tmin_db``, ``tu_db``, ``tl_db``, ``t_db`` (members ×
        frequencies), ``imax``, ``imin`` (binding members), ``family``.
    """
    st = resolve(spec, settings)
    item = spec.specs[st.nodes["tracking"]]
    upper, lower = st.nodes["tracking_bounds"]
    family = family if family is not None else checker_members(spec)
    omega = log_grid(item.omega.min, item.omega.max, points_per_decade or spec.check.points_per_decade)
    t_db = db(frequency_response(spec, family, spec.validate_design(design),
                                 {"T": st.nodes["reference"]}, omega)["T"])
    return {"omega": omega, "t_db": t_db, "tmax_db": t_db.max(axis=0), "tmin_db": t_db.min(axis=0),
            "imax": t_db.argmax(axis=0), "imin": t_db.argmin(axis=0), "family": family,
            "tu_db": db(bound_response(spec, upper, omega)), "tl_db": db(bound_response(spec, lower, omega))}


def tracking_margins(f: Prefilter, data: dict) -> np.ndarray:
    """Absolute-tracking margin of ``F`` at each frequency (worst member), dB."""
    f_db = db(f(1j * data["omega"]))
    return np.minimum(data["tu_db"] - f_db - data["tmax_db"], f_db + data["tmin_db"] - data["tl_db"])


def member_margins(f: Prefilter, data: dict) -> np.ndarray:
    """Absolute-tracking margin of every member at each frequency, dB, shape (members, freqs)."""
    ft = data["t_db"] + db(f(1j * data["omega"]))[None, :]
    return np.minimum(data["tu_db"][None, :] - ft, ft - data["tl_db"][None, :])


def _from_x(x: np.ndarray, nz: int) -> Prefilter:
    z, p = np.exp(x[:nz]), np.exp(x[nz:])
    return Prefilter(float(np.prod(p) / np.prod(z)), tuple(float(v) for v in z), tuple(float(v) for v in p))


def fit_prefilter(spec: Spec, design: dict, settings: ViewSettings | None = None, n_zeros: int = 1,
                  n_poles: int = 2, family: Family | None = None, data: dict | None = None,
                  starts: list | None = None) -> Prefilter:
    """Fit the prefilter with the largest worst-case absolute-tracking margin.

    Parameters
    ----------
    spec : Spec
    design : dict
        The loop (tunable values).
    settings : ViewSettings, optional
    n_zeros, n_poles : int
        Structure ``k·Π(s + z)/Π(s + p)``, ``F(0) = 1``; ``n_poles ≥ n_zeros``.
    family : Family, optional
        Members to fit on (default: the checker's design + random members).
    data : dict, optional
        Precomputed :func:`tracking_data`.
    starts : list of (zeros, poles), optional
        Extra starting points (rad/s).

    Returns
    -------
    Prefilter
        With ``margin_db`` and ``omega_worst`` on the fit members.
    """
    data = data if data is not None else tracking_data(spec, design, settings, family)
    w = data["omega"]
    guesses = [((5.8,), (2.5, 20.0))] if (n_zeros, n_poles) == (1, 2) else []
    lo, hi = np.log(w[0]), np.log(w[-1])
    rng = np.random.default_rng(0)
    for _ in range(3):
        guesses.append((tuple(np.exp(rng.uniform(lo, hi, n_zeros))), tuple(np.exp(rng.uniform(lo, hi, n_poles)))))
    guesses += list(starts or [])

    w2 = w[None, :] ** 2
    c = 20.0 / np.log(10.0)

    def f_db(x):
        z, p = np.exp(x[:n_zeros])[:, None], np.exp(x[n_zeros:])[:, None]
        return (c / 2) * (np.log(1 + w2 / z ** 2).sum(axis=0) - np.log(1 + w2 / p ** 2).sum(axis=0))

    def grad(x):  # d f_db / d log(z_i), d log(p_j): shape (len(x), len(w))
        z, p = np.exp(x[:n_zeros])[:, None], np.exp(x[n_zeros:])[:, None]
        return np.concatenate([-c * w2 / (w2 + z ** 2), c * w2 / (w2 + p ** 2)], axis=0)

    def cons(x):
        f = f_db(x[:-1])
        return np.concatenate([data["tu_db"] - f - data["tmax_db"], f + data["tmin_db"] - data["tl_db"]]) - x[-1]

    def jac(x):
        g = grad(x[:-1]).T
        ones = -np.ones((2 * len(w), 1))
        return np.hstack([np.vstack([-g, g]), ones])

    best = None
    for zs, ps in guesses:
        x0 = np.log(np.concatenate([np.asarray(zs, float), np.asarray(ps, float)]))
        t0 = tracking_margins(_from_x(x0, n_zeros), data).min()
        res = minimize(lambda x: -x[-1], np.r_[x0, t0], jac=lambda x: np.r_[np.zeros(len(x) - 1), -1.0],
                       method="SLSQP", constraints=[{"type": "ineq", "fun": cons, "jac": jac}],
                       bounds=[(lo - 3, hi + 3)] * len(x0) + [(None, None)],
                       options={"maxiter": 300, "ftol": 1e-10})
        for x in (res.x[:-1], x0):
            m = tracking_margins(_from_x(x, n_zeros), data)
            if best is None or m.min() > best[0]:
                best = (m.min(), x, m)
    f = _from_x(best[1], n_zeros)
    f.margin_db = float(best[0])
    f.omega_worst = float(w[np.argmin(best[2])])
    return f


def reference_prefilter(spec: Spec, settings: ViewSettings | None = None) -> Prefilter | None:
    """The spec's published prefilter (``views.reference_prefilter``), held fixed, or ``None``."""
    st = resolve(spec, settings)
    if st.reference_prefilter is None:
        return None
    k, z, p = st.reference_prefilter
    return Prefilter(k, tuple(z), tuple(p))


def with_prefilter_spec(spec: Spec, f: Prefilter, settings: ViewSettings | None = None) -> Spec:
    """A copy of the spec whose only specs are absolute tracking with ``F``:
    ``F·T ≤ T_U`` and ``F·T ≥ T_L`` over the tracking range (for the checker)."""
    st = resolve(spec, settings)
    item = spec.specs[st.nodes["tracking"]]
    raw = copy.deepcopy(spec.raw)
    raw.pop("controller", None)  # spec.raw holds the controller structures expanded into blocks and tunables
    raw.pop("views", None)  # its names refer to the spec's own specs
    raw.pop("simulation", None)
    name = "F_prefilter"
    while name in raw.get("blocks", {}):
        name += "_"
    num = " + ".join(f"({c!r})*s**{len(f.num) - 1 - i}" for i, c in enumerate(f.num))
    den = " + ".join(f"({c!r})*s**{len(f.den) - 1 - i}" for i, c in enumerate(f.den))
    raw["blocks"] = dict(raw["blocks"], **{name: f"({num})/({den})"})
    rng = {"min": item.omega.min, "max": item.omega.max}
    ref = f"{name}*({raw_text(spec, st)})"
    from qftopt.expressions.expr import to_text

    upper, lower = (to_text(b) for b in st.nodes["tracking_bounds"])  # the spread's own, whatever precedes it
    raw["specs"] = [
        {"name": "tracking_upper", "label": item.label, "kind": "upper", "expr": ref, "bound": upper, "omega": rng},
        {"name": "tracking_lower", "label": item.label, "kind": "lower", "expr": ref, "bound": lower, "omega": rng},
    ]
    out = load_spec(raw)
    out.file = spec.file
    return out


def raw_text(spec: Spec, st: ViewSettings) -> str:
    """The reference expression as text."""
    from qftopt.expressions.expr import to_text

    return to_text(st.nodes["reference"])


def verify_absolute_tracking(spec: Spec, design: dict, f: Prefilter, settings: ViewSettings | None = None):
    """The checker's verdict on absolute tracking with prefilter ``f`` (a CheckReport).

    Without loop margins: ``F`` is outside the loop, so they are the design's own (its check
    reports them), and recomputing them would cost about half of this check
    (docs/benchmarks.md, "Figures behind the constants").
    """
    from qftopt.verify.check import check

    derived = with_prefilter_spec(spec, f, settings)
    return check(derived, design, replace(derived.check, loop_margins=False))
