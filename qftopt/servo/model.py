"""Nonlinear model of the paper's valve-controlled pneumatic servo.

The model is eq. (1)-(2) of *QFT Design of a PI Controller with Dynamic
Pressure Feedback for Positioning a Pneumatic Actuator*: a double-rod
cylinder driven by a 5-port proportional valve (FESTO MPYE class), with
polytropic chamber pressure dynamics, the Sanville orifice law and a
first-order spool.  See ``docs/nonlinear_model.md`` for the derivations,
conventions and the comparison with Table I.

State vector (SI units)::

    x = [x_p, v_p, P1, P2, x_v]

* ``x_p`` piston position [m], measured from mid-stroke, positive towards
  chamber 2 (so ``V1 = V10 + A x_p`` and ``V2 = V20 - A x_p``);
* ``v_p`` piston velocity [m/s];
* ``P1``, ``P2`` absolute chamber pressures [Pa];
* ``x_v`` spool displacement [m]; ``x_v > 0`` connects chamber 1 to supply
  and chamber 2 to exhaust.

Sign conventions of the two mass flows (as in eq. (1) and (3) of the paper):

* ``m1dot`` is the mass flow *into* chamber 1 (``dP1 = +gamma R T / V1 m1dot ...``);
* ``m2dot`` is the mass flow *out of* chamber 2 (``dP2 = -gamma R T / V2 m2dot ...``).

Both are positive for ``x_v > 0`` and negative for ``x_v < 0``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

__all__ = [
    "PneumaticParams",
    "TABLE1_CONSISTENT_OVERRIDES",
    "flow_constant",
    "flow_function",
    "orifice_mass_flow",
    "calibrate_valve_gain",
    "balance_pressure",
    "mass_flows",
    "derivatives",
    "equilibrium",
    "flow_gains",
    "LinearModel",
    "linearize",
    "LTIController",
    "pi_pressure_feedback_controller",
    "initial_controller_state",
    "linear_closed_loop",
    "Step",
    "SimulationResult",
    "simulate",
    "STATE_NAMES",
]

STATE_NAMES = ("x_p", "v_p", "P1", "P2", "x_v")

#: Overrides that make the model reproduce Table I of the paper (see
#: ``docs/nonlinear_model.md``, section "Which supply pressure did the paper use").
#: With ``Ps = 5e5`` Pa *absolute* the centred-valve balance pressure is
#: 3.70 bar (Table I: 3.7 bar) and the offset-point ``Cp2`` is 52.0e-10
#: (Table I: 51.8e-10).
TABLE1_CONSISTENT_OVERRIDES: dict[str, float] = {"Ps": 5.0e5}

SIMULATION_CONTROLLER = ("Kp", "Ki", "K_PL", "tau_HP")
"""The gains of :func:`pi_pressure_feedback_controller` a spec's ``simulation.controller`` maps to
tunables (or numbers)."""

SIMULATION_MEMBER_KEYS = ("M", "b", "tau_v", "x_p")
"""What a ``simulation.members`` entry may set: mass, friction, spool time constant, piston position."""

SIMULATION_DEFAULTS = dict(TABLE1_CONSISTENT_OVERRIDES)
"""Parameters a ``simulation:`` section assumes unless it sets them: the supply pressure 5e5 Pa
**absolute**, the reading of the paper's "5 bars" that reproduces Table I (balance pressure
3.70 bar, S = E, velocity constant 0.829 m/(V s)), not the class's 6e5 Pa default."""


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


def flow_constant(gamma: float, R: float) -> float:
    """Flow constant ``C1`` of eq. (2).

    Parameters
    ----------
    gamma : float
        Ratio of specific heats.
    R : float
        Gas constant [J/(kg K)].

    Returns
    -------
    float
        ``C1 = sqrt(gamma/R * (2/(gamma+1))**((gamma+1)/(gamma-1)))``
        [s sqrt(K) / m]; 0.040418 for air (gamma = 1.4, R = 287).
    """
    return math.sqrt(gamma / R * (2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (gamma - 1.0)))


@dataclass(frozen=True)
class PneumaticParams:
    """Physical parameters of the pneumatic servo (SI units, absolute pressures).

    Defaults are the nominal values of Table I of the paper unless stated.

    Parameters
    ----------
    M : float
        Moving mass [kg] (Table I: 1.91).
    b : float
        Viscous damping [N s/m] (Table I: 70).
    A : float
        Piston annulus area [m^2] (Table I: 10.6e-4).
    V10, V20 : float
        Chamber volumes at ``x_p = 0`` [m^3] (Table I nominal 2.64e-4 each;
        ``V10 + V20 = 5.28e-4``).
    kv : float
        Spool position gain [m/V] (Table I: 0.25e-3).
    tau_v : float
        Spool time constant [s] (Table I: 4.2e-3).
    R, T, gamma, alpha : float
        Gas constant [J/(kg K)], supply temperature [K], ratio of specific
        heats, pressure-volume work correction factor (Table I: 287, 300,
        1.4, 0.9).
    Ps : float
        Absolute supply pressure [Pa].  Default 6e5 (5 bar gauge), as
        specified for the project; note that Table I is reproduced by
        ``Ps = 5e5`` (5 bar absolute), see :data:`TABLE1_CONSISTENT_OVERRIDES`.
    Pa : float
        Absolute exhaust (atmospheric) pressure [Pa] (1.013e5).
    Pcr : float
        Critical pressure ratio of the Sanville law (0.2).
    Kf : float or None
        Valve gain [m] (orifice area per unit spool displacement, i.e. port
        width).  ``None`` (default) calibrates it with
        :func:`calibrate_valve_gain` so that the mean of the supply-side and
        exhaust-side flow gains at the centred point ``x_v = 0``,
        ``P1 = P2 = P_cal`` equals ``Cf_nominal``.
    Cf_nominal : float
        Target flow gain for the calibration [kg/(s m)] (Table I: 13.6).
    P_cal : float
        Chamber pressure of the calibration point [Pa] (Table I: 3.7e5).
    xv_max : float
        Spool travel limit [m] (default 1e-3; see the docs for the
        justification).  The spool command ``kv u`` is clipped to
        ``+-xv_max``.
    u_max : float
        Control-voltage saturation [V] (default 10).
    x_min, x_max : float
        End-stop positions [m] (default -+0.24).  The nominal stroke is
        0.5 m but ``V10 + V20 = 5.28e-4 = A * 0.498`` m^3 leaves no dead
        volume, so the stops sit 9 mm inside the geometric ends (where a
        chamber volume would vanish), leaving >= 9.5e-6 m^3 in each chamber.
    k_stop, c_stop : float
        Stiffness [N/m] and damping [N s/m] of the end stops (one-sided
        spring-damper that can only push).
    x_leak : float
        Equivalent leakage opening [m] added to all four metering edges
        (underlap).  Default 0 (no leakage; the paper neglects it).
    V_min : float
        Floor on chamber volumes [m^3] in the right-hand side, a numerical
        guard only (never active with the default stops).
    r_lin : float
        Pressure ratio above which the flow function is replaced by a
        straight line to ``f(1) = 0`` (default 0.999, i.e. for pressure
        differences below 0.1 % of the upstream pressure).  Eq. (2) has an
        infinite slope at ``Pd = Pu``, which stalls stiff integrators when a
        chamber fills up to supply; this regularization changes the flow by
        at most ``f(r_lin) = 0.05`` of the choked value in that band and only
        there.  ``r_lin = 1`` gives eq. (2) exactly.
    """

    M: float = 1.91
    b: float = 70.0
    A: float = 10.6e-4
    V10: float = 2.64e-4
    V20: float = 2.64e-4
    kv: float = 0.25e-3
    tau_v: float = 4.2e-3
    R: float = 287.0
    T: float = 300.0
    gamma: float = 1.4
    alpha: float = 0.9
    Ps: float = 6.0e5
    Pa: float = 1.013e5
    Pcr: float = 0.2
    Kf: float | None = None
    Cf_nominal: float = 13.6
    P_cal: float = 3.7e5
    xv_max: float = 1.0e-3
    u_max: float = 10.0
    x_min: float = -0.24
    x_max: float = 0.24
    k_stop: float = 1.0e7
    c_stop: float = 5.0e3
    x_leak: float = 0.0
    V_min: float = 1.0e-9
    r_lin: float = 0.999
    kf_calibrated: bool = field(default=False, init=False, compare=False)

    def __post_init__(self) -> None:
        positive = ("M", "A", "V10", "V20", "kv", "tau_v", "R", "T", "Ps", "Pa",
                    "xv_max", "u_max", "Cf_nominal", "P_cal", "V_min")
        for name in positive:
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"PneumaticParams.{name} must be a positive finite number, got {val!r}")
        for name in ("b", "k_stop", "c_stop", "x_leak", "alpha"):
            if getattr(self, name) < 0:
                raise ValueError(f"PneumaticParams.{name} must be >= 0")
        if not self.gamma > 1.0:
            raise ValueError("PneumaticParams.gamma must be > 1")
        if not self.Pcr < self.r_lin <= 1.0:
            raise ValueError("PneumaticParams.r_lin must lie in (Pcr, 1]")
        if not 0.0 < self.Pcr < 1.0:
            raise ValueError("PneumaticParams.Pcr must lie in (0, 1)")
        if not self.Ps > self.Pa:
            raise ValueError("PneumaticParams.Ps must exceed Pa")
        if not self.x_min < 0.0 < self.x_max:
            raise ValueError("PneumaticParams requires x_min < 0 < x_max")
        if self.V10 + self.A * self.x_min <= 0 or self.V20 - self.A * self.x_max <= 0:
            raise ValueError(
                "end stops lie beyond the geometric stroke: a chamber volume would be <= 0 "
                f"(V1(x_min) = {self.V10 + self.A * self.x_min:.3g}, "
                f"V2(x_max) = {self.V20 - self.A * self.x_max:.3g} m^3)")
        if self.Kf is None:
            object.__setattr__(self, "Kf", calibrate_valve_gain(self))
            object.__setattr__(self, "kf_calibrated", True)
        elif not (math.isfinite(self.Kf) and self.Kf > 0):
            raise ValueError("PneumaticParams.Kf must be positive (or None to calibrate)")

    # -- helpers -----------------------------------------------------------
    @classmethod
    def from_mapping(cls, d: Mapping[str, Any] | None = None) -> "PneumaticParams":
        """Build parameters from a mapping of overrides.

        Parameters
        ----------
        d : mapping, optional
            ``{field_name: value}``; missing fields keep their defaults.

        Returns
        -------
        PneumaticParams

        Raises
        ------
        ValueError
            If a key is not a field name (the message names the key).
        """
        d = dict(d or {})
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        for key in d:
            if key not in names:
                raise ValueError(f"unknown PneumaticParams key {key!r}; valid keys: {sorted(names)}")
        return cls(**d)

    @classmethod
    def table1(cls, **overrides: Any) -> "PneumaticParams":
        """Parameters with ``Ps = 5e5`` Pa absolute, the reading that reproduces Table I."""
        d = dict(TABLE1_CONSISTENT_OVERRIDES)
        d.update(overrides)
        return cls.from_mapping(d)

    def replace(self, **changes: Any) -> "PneumaticParams":
        """Copy with fields changed (unknown names raise ``ValueError``).

        If this instance's ``Kf`` came from the calibration (``Kf=None``)
        and ``Kf`` is not among ``changes``, it is re-calibrated for the new
        parameters; ``dataclasses.replace`` would instead keep the old value.
        """
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        if self.kf_calibrated and "Kf" not in changes:
            d["Kf"] = None
        d.update(changes)
        return self.from_mapping(d)

    @property
    def C1(self) -> float:
        """Flow constant ``C1`` of eq. (2) [s sqrt(K)/m]."""
        return flow_constant(self.gamma, self.R)

    @property
    def flow_coefficient(self) -> float:
        """``C1 Kf / sqrt(T)`` [s/m]: ``mdot = coeff * opening * Pu * f(Pd/Pu)``."""
        return self.C1 * self.Kf / math.sqrt(self.T)

    def volumes(self, x_p: float) -> tuple[float, float]:
        """Chamber volumes ``(V1, V2)`` [m^3] at piston position ``x_p``."""
        return self.V10 + self.A * x_p, self.V20 - self.A * x_p


# ---------------------------------------------------------------------------
# Orifice law (2)
# ---------------------------------------------------------------------------


def flow_function(r, Pcr: float = 0.2, r_lin: float = 1.0):
    """Dimensionless Sanville flow function ``f(r)`` of eq. (2), ``r = Pd/Pu``.

    ``f = 1`` for ``r <= Pcr`` (choked) and
    ``sqrt(1 - ((r - Pcr)/(1 - Pcr))**2)`` for ``Pcr < r <= 1``; ``r`` is
    clipped to ``[0, 1]``.  For ``r > r_lin`` (if ``r_lin < 1``) the curve is
    replaced by the straight line from ``(r_lin, f(r_lin))`` to ``(1, 0)``
    (see :class:`PneumaticParams`).  Vectorized.
    """
    r = np.clip(np.asarray(r, dtype=float), 0.0, 1.0)
    z = np.maximum(r - Pcr, 0.0) / (1.0 - Pcr)
    f = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    if r_lin < 1.0:
        zl = (r_lin - Pcr) / (1.0 - Pcr)
        fl = math.sqrt(1.0 - zl * zl)
        f = np.where(r > r_lin, fl * (1.0 - r) / (1.0 - r_lin), f)
    return f


def _flow_function_derivative(r, Pcr: float, r_lin: float = 1.0):
    """``df/dr`` (0 in the choked regime, -> -inf as r -> 1 if ``r_lin = 1``)."""
    r = np.asarray(r, dtype=float)
    z = np.maximum(r - Pcr, 0.0) / (1.0 - Pcr)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(r > Pcr, -z / np.sqrt(np.maximum(1.0 - z * z, 0.0)) / (1.0 - Pcr), 0.0)
    if r_lin < 1.0:
        zl = (r_lin - Pcr) / (1.0 - Pcr)
        d = np.where(r > r_lin, -math.sqrt(1.0 - zl * zl) / (1.0 - r_lin), d)
    return d


def orifice_mass_flow(xv_abs, Pu, Pd, params: PneumaticParams):
    """Mass flow through one metering edge, eq. (2) (vectorized).

    Parameters
    ----------
    xv_abs : array_like
        Orifice opening [m] (``|x_v|``, plus leakage if any); negative values
        are treated as closed.
    Pu, Pd : array_like
        Absolute upstream and downstream pressures [Pa].  The formula is
        meant for ``Pu >= Pd``; if ``Pd > Pu`` the flow is returned with
        reversed direction (negative), i.e. ``-mdot(Pd -> Pu)``.
    params : PneumaticParams

    Returns
    -------
    numpy.ndarray
        ``C1 Kf |x_v| Pu / sqrt(T) * f(Pd/Pu)`` [kg/s], positive from
        ``Pu`` to ``Pd``.
    """
    a = np.maximum(np.asarray(xv_abs, dtype=float), 0.0)
    Pu = np.asarray(Pu, dtype=float)
    Pd = np.asarray(Pd, dtype=float)
    hi = np.maximum(Pu, Pd)
    lo = np.minimum(Pu, Pd)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(hi > 0, lo / np.where(hi > 0, hi, 1.0), 1.0)
    mag = params.flow_coefficient * a * hi * flow_function(r, params.Pcr, params.r_lin)
    return np.where(Pu >= Pd, mag, -mag)


def _edge(a: float, Pu: float, Pd: float, c: float, Pcr: float, r_lin: float, f_lin: float) -> float:
    """Scalar fast path of :func:`orifice_mass_flow` (``c = C1 Kf/sqrt(T)``)."""
    if a <= 0.0:
        return 0.0
    if Pu >= Pd:
        hi, lo, sgn = Pu, Pd, 1.0
    else:
        hi, lo, sgn = Pd, Pu, -1.0
    if hi <= 0.0:
        return 0.0
    r = lo / hi
    if r <= Pcr:
        f = 1.0
    elif r > r_lin:
        f = f_lin * (1.0 - r) / (1.0 - r_lin)
    else:
        z = (r - Pcr) / (1.0 - Pcr)
        f = math.sqrt(max(1.0 - z * z, 0.0))
    return sgn * c * a * hi * f


def calibrate_valve_gain(params: PneumaticParams, Cf: float | None = None,
                         P: float | None = None) -> float:
    """Valve gain ``Kf`` [m] matching the mean centred flow gain to ``Cf``.

    At ``x_v = 0`` and ``P1 = P2 = P`` the flow gain of a chamber is
    ``S = c Ps f(P/Ps)`` when the spool moves towards supply and
    ``E = c P f(Pa/P)`` when it moves towards exhaust (``c = C1 Kf/sqrt(T)``).
    For the nominal member (``V1o = V2o``, ``Cp = 0``) the paper's G(s)
    depends on ``Cf1 + Cf2`` only, and that sum is ``S + E`` for either
    direction of the spool; so ``Kf`` is chosen to make ``(S + E)/2 = Cf``
    (which is also the least-squares fit of both gains to ``Cf``).

    Parameters
    ----------
    params : PneumaticParams
        Supplies ``Ps, Pa, Pcr, T, R, gamma``.
    Cf : float, optional
        Target flow gain [kg/(s m)]; default ``params.Cf_nominal``.
    P : float, optional
        Calibration chamber pressure [Pa]; default ``params.P_cal``.

    Returns
    -------
    float
        ``Kf`` [m].
    """
    Cf = params.Cf_nominal if Cf is None else Cf
    P = params.P_cal if P is None else P
    S = params.Ps * float(flow_function(P / params.Ps, params.Pcr))
    E = P * float(flow_function(params.Pa / P, params.Pcr))
    c_per_kf = flow_constant(params.gamma, params.R) / math.sqrt(params.T)
    return Cf / (c_per_kf * 0.5 * (S + E))


def balance_pressure(params: PneumaticParams) -> float:
    """Pressure at which equal supply and exhaust openings pass equal flow.

    Solves ``Ps f(P/Ps) = P f(Pa/P)`` for ``Pa < P < Ps``: the pressure a
    chamber settles to behind a centred valve with equal (small) leakage
    openings to supply and exhaust.  At this pressure the supply-side and
    exhaust-side flow gains are equal, so the centred valve has no kink in
    its flow gain.

    Returns
    -------
    float
        Absolute pressure [Pa]; 4.435e5 for ``Ps = 6e5``, 3.702e5 for
        ``Ps = 5e5`` (``Pa = 1.013e5``).
    """
    Ps, Pa, Pcr = params.Ps, params.Pa, params.Pcr

    def g(P):
        return Ps * float(flow_function(P / Ps, Pcr)) - P * float(flow_function(Pa / P, Pcr))

    return brentq(g, Pa * (1 + 1e-12), Ps * (1 - 1e-12), xtol=1e-6, rtol=1e-14)


# ---------------------------------------------------------------------------
# Valve and right-hand side (1)
# ---------------------------------------------------------------------------


def _openings(xv: float, x_leak: float) -> tuple[float, float]:
    """Openings (towards-positive edge, towards-negative edge)."""
    return max(xv, 0.0) + x_leak, max(-xv, 0.0) + x_leak


def _mass_flows_scalar(P1: float, P2: float, xv: float, p: PneumaticParams,
                       c: float) -> tuple[float, float]:
    a_pos, a_neg = _openings(xv, p.x_leak)
    Pcr, rl = p.Pcr, p.r_lin
    fl = float(flow_function(rl, Pcr))
    m1 = _edge(a_pos, p.Ps, P1, c, Pcr, rl, fl) - _edge(a_neg, P1, p.Pa, c, Pcr, rl, fl)
    m2 = _edge(a_pos, P2, p.Pa, c, Pcr, rl, fl) - _edge(a_neg, p.Ps, P2, c, Pcr, rl, fl)
    return m1, m2


def mass_flows(x, params: PneumaticParams):
    """Chamber mass flows of the 5-port valve (vectorized over leading axes).

    For ``x_v > 0`` chamber 1 is charged from ``Ps`` and chamber 2 vents to
    ``Pa``; for ``x_v < 0`` the reverse; at ``x_v = 0`` (and
    ``x_leak = 0``) all edges are closed.

    Parameters
    ----------
    x : array_like, shape (..., 5)
        State(s) ``[x_p, v_p, P1, P2, x_v]``.
    params : PneumaticParams

    Returns
    -------
    m1dot, m2dot : numpy.ndarray or float
        Flow *into* chamber 1 and flow *out of* chamber 2 [kg/s].
    """
    x = np.asarray(x, dtype=float)
    P1, P2, xv = x[..., 2], x[..., 3], x[..., 4]
    a_pos = np.maximum(xv, 0.0) + params.x_leak
    a_neg = np.maximum(-xv, 0.0) + params.x_leak
    m1 = orifice_mass_flow(a_pos, params.Ps, P1, params) - orifice_mass_flow(a_neg, P1, params.Pa, params)
    m2 = orifice_mass_flow(a_pos, P2, params.Pa, params) - orifice_mass_flow(a_neg, params.Ps, P2, params)
    if m1.ndim == 0:
        return float(m1), float(m2)
    return m1, m2


def derivatives(t: float, x, u: float, Fd: float, params: PneumaticParams) -> np.ndarray:
    """Right-hand side of eq. (1).

    Parameters
    ----------
    t : float
        Time [s] (unused; the plant is time-invariant).
    x : array_like, shape (5,)
        ``[x_p, v_p, P1, P2, x_v]``.
    u : float
        Control voltage [V] (saturated internally at ``+-u_max``; the spool
        set-point ``kv u`` is clipped at ``+-xv_max``).
    Fd : float
        Disturbing force [N], opposing positive ``x_p`` as in eq. (1).
    params : PneumaticParams

    Returns
    -------
    numpy.ndarray, shape (5,)
        ``dx/dt``.
    """
    x_p, v_p, P1, P2, xv = (float(v) for v in x)
    return np.array(plant_rhs(params)(x_p, v_p, P1, P2, xv, float(u), float(Fd)))


@functools.lru_cache(maxsize=64)
def plant_rhs(params: PneumaticParams) -> Callable[..., tuple]:
    """Eq. (1) as a function of plain floats, ``f(x_p, v_p, P1, P2, x_v, u, Fd) -> (dx_p, dv_p,
    dP1, dP2, dx_v)``, with the parameters' derived constants (flow coefficient, ``f(r_lin)``,
    ``gamma R T``) computed once; :func:`derivatives` and :func:`simulate` evaluate it. Inside:
    the orifice law (2) per metering edge (:func:`_edge`), the one-sided spring-damper end stops
    (pushing only), and the spool set-point ``clip(kv clip(u, +-u_max), +-xv_max)``."""
    p = params
    c = p.flow_coefficient
    Pcr, rl = p.Pcr, p.r_lin
    fl = float(flow_function(rl, Pcr))
    Ps, Pa, x_leak = p.Ps, p.Pa, p.x_leak
    V10, V20, A, V_min = p.V10, p.V20, p.A, p.V_min
    gRT = p.gamma * p.R * p.T
    ag = p.alpha * p.gamma
    b, M, tau_v = p.b, p.M, p.tau_v
    x_max, x_min, k_stop, c_stop = p.x_max, p.x_min, p.k_stop, p.c_stop
    u_max, kv, xv_max = p.u_max, p.kv, p.xv_max
    edge = _edge

    def f(x_p: float, v_p: float, P1: float, P2: float, xv: float, u: float, Fd: float) -> tuple:
        a_pos, a_neg = max(xv, 0.0) + x_leak, max(-xv, 0.0) + x_leak
        m1 = edge(a_pos, Ps, P1, c, Pcr, rl, fl) - edge(a_neg, P1, Pa, c, Pcr, rl, fl)
        m2 = edge(a_pos, P2, Pa, c, Pcr, rl, fl) - edge(a_neg, Ps, P2, c, Pcr, rl, fl)
        V1 = max(V10 + A * x_p, V_min)
        V2 = max(V20 - A * x_p, V_min)
        if x_p > x_max:
            fs = min(0.0, -k_stop * (x_p - x_max) - c_stop * v_p)
        elif x_p < x_min:
            fs = max(0.0, k_stop * (x_min - x_p) - c_stop * v_p)
        else:
            fs = 0.0
        dv = (-b * v_p + A * (P1 - P2) - Fd + fs) / M
        dP1 = gRT / V1 * m1 - ag * P1 * A / V1 * v_p
        dP2 = -gRT / V2 * m2 + ag * P2 * A / V2 * v_p
        us = min(max(u, -u_max), u_max)
        dxv = (min(max(kv * us, -xv_max), xv_max) - xv) / tau_v
        return v_p, dv, dP1, dP2, dxv

    return f


# ---------------------------------------------------------------------------
# Operating points and linearization
# ---------------------------------------------------------------------------


def equilibrium(params: PneumaticParams, x_p: float = 0.0, F_d: float = 0.0):
    """Rest state of the servo at position ``x_p`` under load force ``F_d``.

    Without leakage (``x_leak = 0``) the spool is centred (``x_v = 0``, all
    edges closed) and any ``P1, P2`` with ``A (P1 - P2) = F_d`` is an
    equilibrium.  The common level is fixed at the balance pressure
    ``Pb`` of :func:`balance_pressure`: ``P1 = Pb + F_d/(2A)``,
    ``P2 = Pb - F_d/(2A)``.  ``Pb`` is where a centred valve with equal
    supply/exhaust leakage openings holds each chamber, and where the
    supply and exhaust flow gains coincide (no kink at ``x_v = 0``).

    With leakage (``x_leak > 0``) the equilibrium is unique and is solved
    from ``m1dot = m2dot = 0`` and the force balance (unknowns ``P1, P2,
    x_v``).

    Parameters
    ----------
    params : PneumaticParams
    x_p : float
        Piston position [m].
    F_d : float
        Load force [N].

    Returns
    -------
    x0 : numpy.ndarray, shape (5,)
        ``[x_p, 0, P1, P2, x_v]``.
    u0 : float
        Control voltage holding the spool at ``x_v`` [V] (0 without leakage).
    """
    p = params
    if not p.x_min <= x_p <= p.x_max:
        raise ValueError(f"x_p = {x_p} lies outside the end stops [{p.x_min}, {p.x_max}]")
    Pb = balance_pressure(p)
    P1 = Pb + F_d / (2.0 * p.A)
    P2 = Pb - F_d / (2.0 * p.A)
    xv = 0.0
    if p.x_leak > 0.0:
        c = p.flow_coefficient
        scale_m = c * p.x_leak * p.Ps

        def res(z):
            P1_, xv_ = z[0] * 1e5, z[1] * 1e-3
            P2_ = P1_ - F_d / p.A
            m1, m2 = _mass_flows_scalar(P1_, P2_, xv_, p, c)
            return [m1 / scale_m, m2 / scale_m]

        z, info, ier, msg = fsolve(res, [P1 / 1e5, 0.0], full_output=True, xtol=1e-13)
        if ier != 1:
            raise RuntimeError(f"equilibrium with leakage did not converge: {msg}")
        P1, xv = z[0] * 1e5, z[1] * 1e-3
        P2 = P1 - F_d / p.A
        if abs(xv) > p.xv_max:
            raise ValueError("equilibrium needs a spool opening beyond xv_max")
    if not (p.Pa < P2 < p.Ps and p.Pa < P1 < p.Ps):
        raise ValueError(
            f"load force F_d = {F_d} N cannot be held: P1 = {P1:.4g}, P2 = {P2:.4g} Pa "
            f"outside ({p.Pa:.4g}, {p.Ps:.4g})")
    return np.array([x_p, 0.0, P1, P2, xv]), xv / p.kv


def flow_gains(params: PneumaticParams, P1: float, P2: float, xv: float,
               side: str = "mean") -> tuple[float, float, float, float]:
    """Linearized valve coefficients of eq. (3).

    ``dm1 = Cf1 dxv - Cp1 dP1`` (flow into chamber 1) and
    ``dm2 = Cf2 dxv + Cp2 dP2`` (flow out of chamber 2), evaluated
    analytically from eq. (2) for ``Pa <= P_i <= Ps``.

    Parameters
    ----------
    params : PneumaticParams
    P1, P2 : float
        Absolute chamber pressures [Pa].
    xv : float
        Spool position [m].
    side : {"mean", "+", "-"}
        At ``xv = 0`` the flow gain has a kink (supply and exhaust edges
        differ).  ``"+"``/``"-"`` give the one-sided slope for a spool
        moving to positive/negative ``x_v``; ``"mean"`` (default) gives
        their average, which is what a central-difference Jacobian sees.
        Ignored for ``xv != 0``.

    Returns
    -------
    Cf1, Cf2 : float
        Flow gains [kg/(s m)].
    Cp1, Cp2 : float
        Flow-pressure coefficients [kg/(s Pa)].
    """
    p = params
    c = p.flow_coefficient
    Pcr = p.Pcr
    f = lambda r: float(flow_function(r, Pcr, p.r_lin))
    fp = lambda r: float(_flow_function_derivative(r, Pcr, p.r_lin))
    # Phi(Pu, Pd) = Pu f(Pd/Pu); dPhi/dPd = f'(r); dPhi/dPu = f(r) - r f'(r)
    phi_s1 = p.Ps * f(P1 / p.Ps)           # supply -> 1
    phi_e1 = P1 * f(p.Pa / P1)             # 1 -> exhaust
    phi_s2 = p.Ps * f(P2 / p.Ps)           # supply -> 2
    phi_e2 = P2 * f(p.Pa / P2)             # 2 -> exhaust
    if xv > 0:
        wp, wn = 1.0, 0.0
    elif xv < 0:
        wp, wn = 0.0, 1.0
    else:
        wp, wn = {"mean": (0.5, 0.5), "+": (1.0, 0.0), "-": (0.0, 1.0)}[side]
    Cf1 = c * (wp * phi_s1 + wn * phi_e1)
    Cf2 = c * (wp * phi_e2 + wn * phi_s2)
    a_pos, a_neg = _openings(xv, p.x_leak)
    r1s, r1e = P1 / p.Ps, p.Pa / P1
    r2s, r2e = P2 / p.Ps, p.Pa / P2
    # m1 = c [a_pos Phi(Ps,P1) - a_neg Phi(P1,Pa)]
    dm1_dP1 = c * (a_pos * fp(r1s) - a_neg * (f(r1e) - r1e * fp(r1e)))
    # m2 = c [a_pos Phi(P2,Pa) - a_neg Phi(Ps,P2)]
    dm2_dP2 = c * (a_pos * (f(r2e) - r2e * fp(r2e)) - a_neg * fp(r2s))
    return Cf1, Cf2, -dm1_dP1, dm2_dP2


@dataclass
class LinearModel:
    """Linearization ``d(dx)/dt = A dx + B du + E dF_d`` about ``(x0, u0, F_d0)``.

    Iterating yields ``(A, B)`` so ``A, B = linearize(...)`` works.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    x0: np.ndarray
    u0: float
    F_d0: float

    def __iter__(self):
        yield self.A
        yield self.B

    def position_transfer(self, s):
        """``X_p(s)/U(s)`` and ``X_p(s)/F_d(s)`` evaluated at complex ``s`` (array)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        n = self.A.shape[0]
        gu = np.empty(s.shape, complex)
        gd = np.empty(s.shape, complex)
        for i, si in enumerate(s):
            M = si * np.eye(n) - self.A
            gu[i] = np.linalg.solve(M, self.B[:, 0])[0]
            gd[i] = np.linalg.solve(M, self.E[:, 0])[0]
        return gu, gd


_JAC_STEPS = np.array([1e-6, 1e-6, 1.0, 1.0, 1e-9])


def linearize(params: PneumaticParams, x_p: float = 0.0, F_d: float = 0.0,
              x0=None, u0: float | None = None) -> LinearModel:
    """Numerical (central-difference) Jacobian of eq. (1).

    Parameters
    ----------
    params : PneumaticParams
    x_p, F_d : float
        Operating point passed to :func:`equilibrium` (ignored if ``x0`` is
        given).
    x0 : array_like, shape (5,), optional
        Explicit operating state (need not be an equilibrium).
    u0 : float, optional
        Operating input [V]; default from :func:`equilibrium`, or
        ``x0[4]/kv`` if ``x0`` is given.

    Returns
    -------
    LinearModel
        ``A`` (5x5), ``B`` (5x1, per volt) and ``E`` (5x1, per newton).

    Notes
    -----
    At ``x_v = 0`` the valve flow is piecewise linear in ``x_v``; the
    central difference returns the mean of the two one-sided slopes, i.e.
    ``flow_gains(..., side="mean")``.  At the equilibrium of
    :func:`equilibrium` the two slopes are equal anyway.
    """
    if x0 is None:
        x0, u_eq = equilibrium(params, x_p, F_d)
        u0 = u_eq if u0 is None else u0
    else:
        x0 = np.asarray(x0, dtype=float)
        u0 = x0[4] / params.kv if u0 is None else u0
    n = 5
    A = np.empty((n, n))
    for j in range(n):
        h = 1e-6 * max(abs(x0[j]), 1e5) if j in (2, 3) else _JAC_STEPS[j]
        xp_, xm_ = x0.copy(), x0.copy()
        xp_[j] += h
        xm_[j] -= h
        A[:, j] = (derivatives(0, xp_, u0, F_d, params) - derivatives(0, xm_, u0, F_d, params)) / (2 * h)
    hu = 1e-6
    B = ((derivatives(0, x0, u0 + hu, F_d, params) - derivatives(0, x0, u0 - hu, F_d, params)) / (2 * hu))[:, None]
    hf = 1e-3
    E = ((derivatives(0, x0, u0, F_d + hf, params) - derivatives(0, x0, u0, F_d - hf, params)) / (2 * hf))[:, None]
    return LinearModel(A=A, B=B, E=E, x0=x0, u0=float(u0), F_d0=float(F_d))


# ---------------------------------------------------------------------------
# Controller
# ---------------------------------------------------------------------------


@dataclass
class LTIController:
    """Continuous LTI controller ``xc' = A xc + B w``, ``u = C xc + D w``.

    The input vector is ``w = [r, x_p, P_L]`` (reference [m], measured
    position [m], load pressure ``P1 - P2`` [Pa]); the output is the control
    voltage ``u`` [V] (before saturation).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input_names: tuple[str, ...] = ("r", "x_p", "P_L")

    def __post_init__(self) -> None:
        self.A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = self.A.shape[0] if self.A.size else 0
        self.A = self.A.reshape(n, n)
        self.B = np.asarray(self.B, dtype=float).reshape(n, 3)
        self.C = np.asarray(self.C, dtype=float).reshape(1, n)
        self.D = np.asarray(self.D, dtype=float).reshape(1, 3)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @classmethod
    def from_control(cls, sys) -> "LTIController":
        """Wrap a python-control state-space system with 3 inputs and 1 output."""
        import control

        ss = control.ss(sys)
        if ss.ninputs != 3 or ss.noutputs != 1:
            raise ValueError("controller must have inputs [r, x_p, P_L] and one output u")
        return cls(np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), np.asarray(ss.D))

    def output(self, xc, w) -> float:
        return float((self.C @ xc + self.D @ w)[0])

    def deriv(self, xc, w) -> np.ndarray:
        return self.A @ xc + self.B @ w

    def evaluate(self, xc, w) -> tuple:
        """``(output(xc, w), deriv(xc, w))`` in one call (the same arithmetic)."""
        return float((self.C @ xc + self.D @ w)[0]), self.A @ xc + self.B @ w

    def outputs(self, XC, W) -> np.ndarray:
        """:meth:`output` at many points at once: states ``XC`` (N, n), inputs ``W`` (N, 3)."""
        return np.asarray(XC, dtype=float) @ self.C[0] + np.asarray(W, dtype=float) @ self.D[0]


def pi_pressure_feedback_controller(Kp: float, Ki: float, K_PL: float = 0.0, tau_HP: float = 1.0 / 15.0,
                                    prefilter_num: Sequence[float] | None = None,
                                    prefilter_den: Sequence[float] | None = None) -> LTIController:
    """The paper's controller ``u = Gc (F r - x_p) - H P_L`` (Fig. 2b).

    ``Gc = (Kp s + Ki)/s`` [V/m], ``H = K_PL tau_HP s/(tau_HP s + 1)`` [V/Pa],
    ``F = prefilter_num/prefilter_den`` (default 1).  Built with
    ``control.interconnect``.

    Parameters
    ----------
    Kp, Ki : float
        PI gains [V/m], [V/(m s)].
    K_PL : float
        Load-pressure feedback gain [V/Pa] (0: no inner loop).
    tau_HP : float
        High-pass filter time constant [s] (paper: 1/15).
    prefilter_num, prefilter_den : sequence of float, optional
        Prefilter polynomial coefficients (highest power first), e.g.
        ``[8.6, 8.6*5.8]`` and ``[1, 22.5, 50]`` for eq. (16).

    Returns
    -------
    LTIController
    """
    import control

    blocks = []
    if prefilter_num is None and prefilter_den is None:
        rf = "r"
    else:
        num = [1.0] if prefilter_num is None else list(prefilter_num)
        den = [1.0] if prefilter_den is None else list(prefilter_den)
        blocks.append(control.tf(num, den, inputs="r", outputs="rf", name="F"))
        rf = "rf"
    blocks.append(control.summing_junction(inputs=[rf, "-xp"], output="e", name="err"))
    blocks.append(control.tf([Kp, Ki], [1.0, 0.0], inputs="e", outputs="uc", name="Gc"))
    if K_PL != 0.0:
        blocks.append(control.tf([K_PL * tau_HP, 0.0], [tau_HP, 1.0], inputs="pl", outputs="uh", name="H"))
        blocks.append(control.summing_junction(inputs=["uc", "-uh"], output="u", name="usum"))
        sys = control.interconnect(blocks, inplist=["r", "xp", "pl"], outlist=["u"])
    else:
        blocks.append(control.summing_junction(inputs=["uc", "-pl0"], output="u", name="usum"))
        blocks.append(control.tf([0.0], [1.0], inputs="pl", outputs="pl0", name="H0"))
        sys = control.interconnect(blocks, inplist=["r", "xp", "pl"], outlist=["u"])
    return LTIController.from_control(sys)


def initial_controller_state(controller: LTIController, w0, u0: float = 0.0) -> np.ndarray:
    """Controller state at rest with constant inputs ``w0`` producing ``u0``.

    Least-squares solution of ``A xc + B w0 = 0``, ``C xc + D w0 = u0``
    (exact when such a state exists, e.g. for the PI controller with
    ``F(0) r0 = x_p0``).
    """
    w0 = np.asarray(w0, dtype=float)
    n = controller.n_states
    if n == 0:
        return np.zeros(0)
    lhs = np.vstack([controller.A, controller.C])
    rhs = np.concatenate([-controller.B @ w0, [u0 - float((controller.D @ w0)[0])]])
    return np.linalg.lstsq(lhs, rhs, rcond=None)[0]


def linear_closed_loop(lin: LinearModel, controller: LTIController):
    """Linear closed loop of a :class:`LinearModel` with an :class:`LTIController`.

    States ``[dx (5), xc]``; inputs ``[r, dF_d]``; outputs ``[dx_p, du]``.
    Saturations are ignored.  ``r`` enters as an absolute reference, so use
    deviations about an operating point with ``x_p0 = 0`` and ``P_L0 = 0``
    (or shift ``r`` accordingly).

    Returns
    -------
    Acl, Bcl, Ccl, Dcl : numpy.ndarray
    """
    n, nc = 5, controller.n_states
    Cy = np.zeros((3, n))  # w = [r, x_p, P_L] = Wr r + Cy x
    Cy[1, 0] = 1.0
    Cy[2, 2], Cy[2, 3] = 1.0, -1.0
    Wr = np.array([[1.0], [0.0], [0.0]])
    Dc, Cc = controller.D, controller.C
    # u = Cc xc + Dc (Wr r + Cy x)
    Acl = np.block([[lin.A + lin.B @ Dc @ Cy, lin.B @ Cc],
                    [controller.B @ Cy, controller.A]])
    Bcl = np.block([[lin.B @ Dc @ Wr, lin.E],
                    [controller.B @ Wr, np.zeros((nc, 1))]])
    Ccl = np.zeros((2, n + nc))
    Ccl[0, 0] = 1.0
    Ccl[1, :] = np.concatenate([(Dc @ Cy)[0], Cc[0]])
    Dcl = np.array([[0.0, 0.0], [float((Dc @ Wr)[0, 0]), 0.0]])
    return Acl, Bcl, Ccl, Dcl


# ---------------------------------------------------------------------------
# Simulation
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Step:
    """Step signal ``initial`` for ``t < t_step``, ``initial + amplitude`` after.

    Its ``breakpoints`` are used by :func:`simulate` to restart integration.
    """

    t_step: float
    amplitude: float
    initial: float = 0.0

    def __call__(self, t: float) -> float:
        return self.initial + (self.amplitude if t >= self.t_step else 0.0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return (self.t_step,)


@dataclass
class SimulationResult:
    """Output of :func:`simulate`.

    Attributes
    ----------
    t : ndarray (N,)
    x : ndarray (N, 5)
        Plant states ``[x_p, v_p, P1, P2, x_v]``.
    xc : ndarray (N, nc)
        Controller states.
    u : ndarray (N,)
        Applied (saturated) control voltage [V].
    u_cmd : ndarray (N,)
        Controller output before saturation [V].
    m1dot, m2dot : ndarray (N,)
        Mass flow into chamber 1 and out of chamber 2 [kg/s].
    reference, disturbance : ndarray (N,)
    events : list of (float, str)
        Integration restarts (event time and name).
    n_restarts : int
    success : bool
    message : str
    """

    t: np.ndarray
    x: np.ndarray
    xc: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    m1dot: np.ndarray
    m2dot: np.ndarray
    reference: np.ndarray
    disturbance: np.ndarray
    events: list = field(default_factory=list)
    n_restarts: int = 0
    success: bool = True
    message: str = ""

    @property
    def x_p(self) -> np.ndarray:
        return self.x[:, 0]

    @property
    def P1(self) -> np.ndarray:
        return self.x[:, 2]

    @property
    def P2(self) -> np.ndarray:
        return self.x[:, 3]

    @property
    def x_v(self) -> np.ndarray:
        return self.x[:, 4]


def _as_signal(sig) -> Callable[[float], float]:
    if callable(sig):
        return sig
    val = float(sig)
    return lambda t: val


def simulate(params: PneumaticParams, controller, t_span: tuple[float, float], x0=None,
             reference=0.0, disturbance=0.0, xc0=None, t_eval=None, method: str = "LSODA",
             rtol: float = 1e-7, atol=None, max_step: float = np.inf,
             breakpoints: Sequence[float] = (), use_events: bool = True,
             max_restarts: int = 400) -> SimulationResult:
    """Simulate the nonlinear servo in closed loop (or open loop).

    Parameters
    ----------
    params : PneumaticParams
    controller : LTIController or callable
        An :class:`LTIController` with inputs ``[r, x_p, P_L]`` (its states
        are integrated with the plant), or a function ``u(t, x)`` returning
        the voltage (open loop / static feedback).
    t_span : (float, float)
    x0 : array_like (5,), optional
        Initial plant state; default ``equilibrium(params, 0, F_d(t0))``.
    reference, disturbance : float or callable
        ``r(t)`` [m] and ``F_d(t)`` [N].  Objects with a ``breakpoints``
        attribute (e.g. :class:`Step`) add their discontinuity times to
        ``breakpoints``.
    xc0 : array_like, optional
        Initial controller state; default :func:`initial_controller_state`
        for the inputs at ``t0`` and ``u0 = x0[4]/kv`` when such a rest state
        exists exactly, otherwise zeros (e.g. a reference step at ``t0``,
        matching ``scipy.signal.lsim`` with zero initial state).
    t_eval : array_like, optional
        Output times; default: the solver's steps.
    method : str
        ``solve_ivp`` method; a stiff one (``"LSODA"``, ``"BDF"``, ``"Radau"``).
    rtol, atol : float or array
        Tolerances; ``atol`` defaults to scales 1e-9 m, 1e-8 m/s, 1e-3 Pa,
        1e-11 m (spool) and 1e-10 for controller states.
    max_step : float
    breakpoints : sequence of float
        Times at which the inputs are discontinuous (integration restarts).
    use_events : bool
        Restart integration at the non-smooth points of the right-hand side:
        ``x_v = 0`` (valve direction), ``Pd/Pu = Pcr`` on each metering edge
        (choked/subsonic), the spool-command and voltage saturation limits
        and the end stops.
    max_restarts : int
        After this many event restarts the events are switched off (guards
        against chattering, e.g. ``x_v`` oscillating about 0 at rest).

    Returns
    -------
    SimulationResult
    """
    p = params
    r_fun = _as_signal(reference)
    d_fun = _as_signal(disturbance)
    t0, t1 = float(t_span[0]), float(t_span[1])
    bps = set(float(b) for b in breakpoints)
    for sig in (reference, disturbance):
        bps.update(float(b) for b in getattr(sig, "breakpoints", ()))
    bps = sorted(b for b in bps if t0 < b < t1)

    # Inputs are evaluated strictly inside the current breakpoint interval so
    # that a step at a breakpoint is seen only by the segment after it.
    seg = [t0, t1]

    def _sig_t(t):
        lo, hi = seg
        d = 1e-10 * max(1.0, abs(t))
        return min(max(t, lo + d), hi - d) if hi - lo > 4 * d else t

    if x0 is None:
        x0, _ = equilibrium(p, 0.0, d_fun(t0))
    x0 = np.asarray(x0, dtype=float).reshape(5)

    is_lti = isinstance(controller, LTIController)
    nc = controller.n_states if is_lti else 0
    if is_lti:
        w0 = np.array([r_fun(t0), x0[0], x0[2] - x0[3]])
        if xc0 is None:
            xc0 = initial_controller_state(controller, w0, x0[4] / p.kv)
            resid = np.concatenate([controller.deriv(xc0, w0),
                                    [controller.output(xc0, w0) - x0[4] / p.kv]])
            if np.max(np.abs(resid)) > 1e-9 * (1.0 + np.max(np.abs(w0))):
                xc0 = np.zeros(nc)  # inputs at t0 admit no rest state (e.g. step at t0)
        xc0 = np.asarray(xc0, dtype=float).reshape(nc)

        # the controller's output and state derivative at (t, y), remembered for the last
        # point asked: solve_ivp evaluates the four voltage events at the same (t, y)
        # (and the input segment, which decides the reference's side of a step)
        memo: list = [None, None]

        def control_at(t, y):
            key = (t, seg[0], seg[1], y.tobytes())
            if memo[0] != key:
                w = np.array([r_fun(_sig_t(t)), y[0], y[2] - y[3]])
                memo[0], memo[1] = key, controller.evaluate(y[5:], w)
            return memo[1]

        def u_of(t, y):
            return control_at(t, y)[0]
    else:
        xc0 = np.zeros(0)

        def u_of(t, y):
            return float(controller(t, y[:5]))

    plant = plant_rhs(p)

    def rhs(t, y):
        x_p, v_p, P1, P2, xv = y[:5].tolist()
        if nc:
            u, dxc = control_at(t, y)
            out = np.empty(5 + nc)
            out[:5] = plant(x_p, v_p, P1, P2, xv, u, float(d_fun(_sig_t(t))))
            out[5:] = dxc
            return out
        return np.array(plant(x_p, v_p, P1, P2, xv, u_of(t, y), float(d_fun(_sig_t(t)))))

    if atol is None:
        atol = np.concatenate([[1e-9, 1e-8, 1e-3, 1e-3, 1e-11], np.full(nc, 1e-10)])

    # --- event functions (non-smooth points of the RHS) --------------------
    def _ev(name, fun, scale):
        fun.terminal = True
        fun.direction = 0
        fun.__name__ = name
        fun.scale = scale
        return fun

    Pcr = p.Pcr

    def edge_ratio_event(which):
        def g(t, y):
            P = y[2] if which in ("s1", "e1") else y[3]
            if which in ("s1", "s2"):
                hi, lo = max(p.Ps, P), min(p.Ps, P)
            else:
                hi, lo = max(P, p.Pa), min(P, p.Pa)
            return lo - Pcr * hi
        return g

    stroke = p.x_max - p.x_min
    all_events = [
        _ev("x_v=0", lambda t, y: y[4], p.xv_max),
        _ev("choke s->1", edge_ratio_event("s1"), p.Ps),
        _ev("choke 1->a", edge_ratio_event("e1"), p.Ps),
        _ev("choke s->2", edge_ratio_event("s2"), p.Ps),
        _ev("choke 2->a", edge_ratio_event("e2"), p.Ps),
        _ev("spool cmd +lim", lambda t, y: p.kv * u_of(t, y) - p.xv_max, p.xv_max),
        _ev("spool cmd -lim", lambda t, y: p.kv * u_of(t, y) + p.xv_max, p.xv_max),
        _ev("u +lim", lambda t, y: u_of(t, y) - p.u_max, p.u_max),
        _ev("u -lim", lambda t, y: u_of(t, y) + p.u_max, p.u_max),
        _ev("stop max", lambda t, y: y[0] - p.x_max, stroke),
        _ev("stop min", lambda t, y: y[0] - p.x_min, stroke),
    ]

    t_eval_arr = None if t_eval is None else np.asarray(t_eval, dtype=float)
    ts, ys = [], []
    ev_log: list[tuple[float, str]] = []
    n_restarts = 0
    excluded: set[int] = set()
    y = np.concatenate([x0, xc0])
    t = t0
    seg_ends = bps + [t1]
    success, message = True, ""
    guard_dt = 1e-6 * (t1 - t0)
    guard_len, was_guard = guard_dt, False
    k_seg = 0
    t_last_out = -np.inf
    while t < t1 and k_seg < len(seg_ends):
        t_end = seg_ends[k_seg]
        if t_end <= t:
            k_seg += 1
            continue
        seg[0] = seg_ends[k_seg - 1] if k_seg > 0 else t0
        seg[1] = t_end
        evs = []
        idx_map = []
        guarded = False
        if use_events and n_restarts < max_restarts:
            for i, e in enumerate(all_events):
                # The event that just fired, and any event sitting exactly on its
                # switching surface at the segment start, would be reported again
                # at t0 by solve_ivp: leave them out for a short guard interval.
                if i in excluded or abs(e(t, y)) <= 1e-9 * e.scale:
                    guarded = True
                else:
                    evs.append(e)
                    idx_map.append(i)
        # back off exponentially while an event keeps sitting on its surface
        # (e.g. x_v = 0 exactly while the servo is at rest)
        guard_len = guard_len * 2.0 if (guarded and was_guard) else guard_dt
        is_guard = guarded and t + guard_len < t_end
        if is_guard:
            t_end = t + guard_len
        was_guard = is_guard
        try:
            sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                            max_step=max_step, events=evs or None,
                            dense_output=t_eval_arr is not None)
        except ValueError:
            # event root bracketing failed (an event function grazing zero):
            # integrate a short guard interval without events, then go on.
            is_guard = t + guard_dt < t_end
            t_end = t + guard_dt if is_guard else t_end
            sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                            max_step=max_step, dense_output=t_eval_arr is not None)
        if sol.status == -1:
            success, message = False, sol.message
            if sol.t.size and t_eval_arr is None:
                ts.append(sol.t[1:] if ts else sol.t)
                ys.append(sol.y.T[1:] if ts else sol.y.T)
            break
        fired = None
        if sol.status == 1:
            for j, tev in enumerate(sol.t_events):
                if len(tev):
                    fired = j
                    break
        t_stop = float(sol.t[-1])
        y_stop = sol.y[:, -1]
        if t_eval_arr is None:
            tt, yy = sol.t, sol.y.T
            if ts:  # drop duplicated segment start
                tt, yy = tt[1:], yy[1:]
        else:
            last = t_eval_arr < t if not ts else t_eval_arr <= t_last_out
            mask = ~last & (t_eval_arr <= t_stop)
            tt = t_eval_arr[mask]
            yy = sol.sol(tt).T if tt.size else np.zeros((0, y.size))
        if tt.size:
            ts.append(tt)
            ys.append(yy)
            t_last_out = tt[-1]
        if fired is not None:
            i_global = idx_map[fired]
            excluded = {i_global}
            n_restarts += 1
            ev_log.append((float(t_stop), all_events[i_global].__name__))
        else:
            excluded = set()
            if not is_guard:
                k_seg += 1
        t, y = float(t_stop), np.asarray(y_stop, dtype=float)

    seg[0], seg[1] = t0, t1  # output: plain (right-continuous) signal values
    T_ = np.concatenate(ts) if ts else np.array([t0])
    Y_ = np.vstack(ys) if ys else y[None, :]
    X = Y_[:, :5]
    XC = Y_[:, 5:]
    if is_lti:
        r_in = np.array([r_fun(_sig_t(ti)) for ti in T_.tolist()])
        u_cmd = controller.outputs(XC, np.column_stack([r_in, X[:, 0], X[:, 2] - X[:, 3]]))
    else:
        u_cmd = np.array([u_of(ti, yi) for ti, yi in zip(T_, Y_)])
    u_app = np.clip(u_cmd, -p.u_max, p.u_max)
    m1, m2 = mass_flows(X, p)
    return SimulationResult(
        t=T_, x=X, xc=XC, u=u_app, u_cmd=u_cmd, m1dot=np.asarray(m1), m2dot=np.asarray(m2),
        reference=np.array([r_fun(ti) for ti in T_]), disturbance=np.array([d_fun(ti) for ti in T_]),
        events=ev_log, n_restarts=n_restarts, success=success, message=message)
