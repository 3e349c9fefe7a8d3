"""Simulated frequency-response measurements (FRD) of the nonlinear pneumatic servo.

Stepped-sine experiments on the paper's eq. (1)–(2) (:mod:`qftopt.servo.model`), done as
an experimenter would on the rig: the servo integrates (its position drifts), so it is held by
a weak proportional position loop ``u = e − Kp (x_p − x_p0)``; one experiment excites the
valve voltage (``e``), a second one the disturbing force ``d`` acting on the load. After the
transient has died out, the first harmonic of the applied voltage, the applied force, the
position and the load pressure ``P_L = P1 − P2`` is fitted by least squares over a whole number
of periods, with Gaussian sensor noise added to the sampled position and load pressure. At
each frequency the two experiments give the open-loop 2-input, 2-output response from the
linear relation ``[x; P_L] = H [u; d]`` (exact for a linear plant, whatever the loop):

=======  ==========  ============================================================
channel  unit        linear model (blocks of ``specs/paper.yaml``)
=======  ==========  ============================================================
``Px``   m/V         ``G1 G2``
``Pp``   Pa/V        ``G1 G2 (M s² + b s)/A``
``Pdx``  m/N         ``G2``
``Pdp``  Pa/N        ``(G2 (M s² + b s) − 1)/A``
=======  ==========  ============================================================

The force ``d`` is counted positive towards positive ``x_p``: ``d = −F_d`` of eq. (1) and (4),
the sign under which the disturbance enters the paper's eq. (10) and (14)
(``T_D = G_d/(1 + L_O + L_I)``, ``G_d = G_2 (G_1 H/A + 1)``). See ``docs/measurement.md``.
"""

from __future__ import annotations

import math
import shlex
import time
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from qftopt.common.output import write_text
from qftopt.common.progress import progress
from qftopt.errors import SpecError
from qftopt.servo import model as pm
from qftopt.common.workers import fork_map
from qftopt.servo.section import parse_simulation
from qftopt.spec.format import ParameterKind, log_grid

__all__ = ["CHANNELS", "CHANNEL_EXPRESSIONS", "CHANNEL_UNITS", "DEFAULT_NOISE", "Experiment", "MeasureMember",
           "Point", "default_members", "default_omega", "measure", "measure_points", "member_labels", "rows",
           "write_csv", "read_csv", "csv_header", "linear_channels", "jacobian_channels", "relative_errors"]

CHANNELS = ("Px", "Pp", "Pdx", "Pdp")
"""The measured transfer channels, in the order of the files."""

CHANNEL_EXPRESSIONS = {
    "Px": "G1*G2",
    "Pp": "G1*G2*(M*s**2 + b*s)/A",
    "Pdx": "G2",
    "Pdp": "(G2*(M*s**2 + b*s) - 1)/A",
}
"""The linear model of each channel in the blocks of ``specs/paper.yaml``."""

CHANNEL_UNITS = {"Px": "m/V", "Pp": "Pa/V", "Pdx": "m/N", "Pdp": "Pa/N"}
CHANNEL_TEXT = {"Px": "u -> x_p", "Pp": "u -> P_L", "Pdx": "d -> x_p", "Pdp": "d -> P_L"}

DEFAULT_NOISE = {"x": 1.0e-6, "P_L": 100.0}
"""Standard deviations of the sensor noise added to each sample: position (m), load pressure (Pa)."""

DEFAULT_POSITIONS = (-0.1, 0.0, 0.1)
CSV_COLUMNS = "member,omega,real,imag"
_HARMONICS = 3  # harmonics 1..3 fitted together (the 2nd and 3rd measure the distortion)


# --------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class MeasureMember:
    """One operating point and load of the servo to measure.

    Parameters
    ----------
    x_p : float
        Piston position, m from mid-stroke (``V1o = V10 + A x_p``).
    M : float
        Moving mass, kg.
    b : float
        Viscous damping, N s/m.
    tau_v : float
        Spool time constant, s.
    load : float
        Static load force, N, held during the experiment (the ``F_d`` of eq. (1) at rest:
        ``P1 − P2 = load/A``). 0: the unloaded rest state, the centred valve of Table I.
    """

    x_p: float = 0.0
    M: float = 1.91
    b: float = 70.0
    tau_v: float = 4.2e-3
    load: float = 0.0

    def label(self, b_nominal: float | None = None, tau_v_nominal: float | None = None) -> str:
        """A readable name, e.g. ``xp-0.10_M2.01_centred``.

        Parameters
        ----------
        b_nominal, tau_v_nominal : float, optional
            The nominal values: ``b`` and ``tau_v`` are named only when they differ from them
            (``_b60``, ``_tv5ms``).

        Returns
        -------
        str
            Position (m, signed, two decimals), mass (kg), then ``centred`` (no load) or the
            static load (``load+100N``).
        """
        text = f"xp{self.x_p:+.2f}_M{self.M:.2f}"
        if b_nominal is not None and not math.isclose(self.b, b_nominal, rel_tol=1e-12):
            text += f"_b{self.b:g}"
        if tau_v_nominal is not None and not math.isclose(self.tau_v, tau_v_nominal, rel_tol=1e-12):
            text += f"_tv{1e3 * self.tau_v:g}ms"
        return text + ("_centred" if self.load == 0 else f"_load{self.load:+g}N")


@dataclass(frozen=True)
class Experiment:
    """How the stepped-sine experiments are run (SI units).

    Parameters
    ----------
    Kp : float
        Gain of the weak proportional position loop that holds the servo, V/m.
    sample_rate : float
        Sampling rate of the recorded signals, Hz.
    settle : float or None
        Time from the start of the excitation to the start of the record, s. ``None``: nine
        time constants of the slowest decaying closed-loop mode of the member (1.98 s at
        ``Kp = 5`` on the paper's nominal member).
    record : float
        Shortest record, s: the record is the smallest whole number of periods (at least one)
        that lasts this long and, with noise, long enough for ``noise_error``.
    noise_error : float
        Wanted relative rms error, caused by the noise, of each fitted output harmonic
        (``2 σ / (A √N)`` for ``N`` samples of a sine of amplitude ``A`` in noise of standard
        deviation ``σ``, with ``A`` the predicted amplitude): where the response is weak the
        record is lengthened, up to ``max_record``.
    max_record : float
        Longest record, s (at least one period).
    x_amplitude : float
        Largest position amplitude, m.
    pressure_amplitude : float
        Largest load-pressure amplitude, Pa.
    spool_amplitude : float
        Largest spool amplitude, m.
    voltage_amplitude : float
        Largest valve-voltage amplitude, V (keeps the spool command ``kv u`` inside its
        1 mm limit: 3.5 V is 0.875 mm).
    force_amplitude : float
        Largest force amplitude, N.
    rtol : float
        Relative tolerance of the integrator (LSODA, on the deviations from the rest state).

    Notes
    -----
    At each frequency the excitation amplitude is the largest for which the member's
    linearization predicts every steady amplitude within its limit — what a pilot run gives
    an experimenter. The limits keep the pressures and the stroke small-signal while the
    high-frequency responses stay above the noise.
    """

    Kp: float = 5.0
    sample_rate: float = 10_000.0
    settle: float | None = None
    record: float = 1.0
    noise_error: float = 0.01
    max_record: float = 150.0
    x_amplitude: float = 2.0e-3
    pressure_amplitude: float = 5.0e3
    spool_amplitude: float = 2.0e-4
    voltage_amplitude: float = 3.5
    force_amplitude: float = 100.0
    rtol: float = 1.0e-6

    def validate(self) -> "Experiment":
        """Check the settings; return ``self``.

        Raises
        ------
        SpecError
            Naming the setting that is not a positive finite number.
        """
        for name in ("Kp", "sample_rate", "record", "noise_error", "max_record", "x_amplitude", "pressure_amplitude",
                     "spool_amplitude", "voltage_amplitude", "force_amplitude", "rtol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise SpecError(f"expected a positive number, got {v!r}", f"experiment.{name}")
        if self.settle is not None and not (math.isfinite(self.settle) and self.settle >= 0):
            raise SpecError(f"expected a time >= 0 s, got {self.settle!r}", "experiment.settle")
        if self.rtol >= 1e-2:
            raise SpecError(f"expected a tolerance below 1e-2, got {self.rtol:g}", "experiment.rtol")
        return self


@dataclass
class Point:
    """The measured response of one member at one frequency.

    Attributes
    ----------
    member : str
        The member's label.
    omega : float
        Frequency, rad/s.
    values : dict
        Channel → complex response.
    amplitudes : dict
        Excitation amplitudes: ``e`` (V, added to the loop's voltage) and ``d`` (N).
    signals : dict
        Fitted first-harmonic amplitudes of both experiments (``u``, ``x``, ``P_L``, ``d``
        → ``(voltage experiment, force experiment)``), and the record lengths.
    distortion : float
        Largest ratio of the 2nd and 3rd harmonics to the first (rms) of ``x`` and ``P_L``
        over both experiments (noise-free signals).
    spool_peak : float
        Largest ``|x_v|`` during the records, m.
    seconds : float
        Computing time of both experiments, s.
    """

    member: str
    omega: float
    values: dict
    amplitudes: dict
    signals: dict = field(default_factory=dict)
    distortion: float = 0.0
    spool_peak: float = 0.0
    seconds: float = 0.0


# --------------------------------------------------------------------------- members, frequencies


def _base_params(spec):
    sim = parse_simulation(spec)
    if sim is None:
        raise SpecError("the spec has no simulation: section (its model parameters are what is measured; "
                        "see docs/simulation.md)", "simulation", file=spec.file)
    return sim.params


def _spec_value(spec, name: str, which: str, default: float) -> float:
    p = spec.parameters.get(name)
    if p is None:
        return default
    if p.kind is ParameterKind.FIXED:
        return float(p.value)
    if p.kind is ParameterKind.UNCERTAIN:
        return float(getattr(p, which))
    return default


def default_members(spec, positions: Sequence[float] = DEFAULT_POSITIONS, masses: Sequence[float] | None = None,
                    loads: Sequence[float] = (0.0,), nominal: bool = True) -> list[MeasureMember]:
    """The members measured by default: positions × masses × loads, nominal member first.

    Parameters
    ----------
    spec : Spec
        Supplies the mass range (``M`` min and max) and the nominal ``M``, ``b``, ``tau_v``.
    positions : sequence of float
        Piston positions, m (default −0.1, 0, +0.1).
    masses : sequence of float, optional
        Moving masses, kg (default: the spec's ``M`` min and max).
    loads : sequence of float
        Static loads, N (default: none, the centred valve).
    nominal : bool
        Put the nominal member (mid-stroke, nominal mass, no load) first, if not among them.

    Returns
    -------
    list of MeasureMember
    """
    p = _base_params(spec)
    if masses is None:
        masses = (_spec_value(spec, "M", "min", p.M), _spec_value(spec, "M", "max", p.M))
    b = _spec_value(spec, "b", "nominal", p.b)
    tau_v = _spec_value(spec, "tau_v", "nominal", p.tau_v)
    out = [MeasureMember(float(x), float(m), b, tau_v, float(f)) for f in loads for x in positions for m in masses]
    if nominal:
        nom = MeasureMember(0.0, _spec_value(spec, "M", "nominal", p.M), b, tau_v, 0.0)
        if nom not in out:
            out.insert(0, nom)
    return out


def default_omega(spec=None, points_per_decade: int = 12, omega_min: float | None = None,
                  omega_max: float | None = None) -> np.ndarray:
    """Log-spaced frequencies covering the spec's frequency ranges.

    Parameters
    ----------
    spec : Spec, optional
        Its specs' ``omega`` ranges give the default ends (lowest min, highest max); without
        specs 0.1 and 1000 rad/s.
    points_per_decade : int
    omega_min, omega_max : float, optional
        The ends, rad/s, instead of the spec's.

    Returns
    -------
    numpy.ndarray
        ``10**(k/points_per_decade)`` inside the range plus both ends, ascending, rad/s
        (:func:`qftopt.spec.format.log_grid`): 49 points over 0.1–1000 at 12 per decade.

    Raises
    ------
    SpecError
        If the range is empty or not positive, or ``points_per_decade`` is below 1.
    """
    items = list(spec.specs) if spec is not None else []
    lo = omega_min if omega_min is not None else (min(i.omega.min for i in items) if items else 0.1)
    hi = omega_max if omega_max is not None else (max(i.omega.max for i in items) if items else 1000.0)
    if not (isinstance(points_per_decade, int) and points_per_decade >= 1):
        raise SpecError(f"expected a whole number >= 1, got {points_per_decade!r}", "--points-per-decade")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise SpecError(f"expected 0 < omega_min < omega_max, got {lo:g} and {hi:g} rad/s", "--omega-min")
    return log_grid(float(lo), float(hi), points_per_decade)


def _member_params(base, member: MeasureMember, where: str = "members"):
    try:
        p = base.replace(M=member.M, b=member.b, tau_v=member.tau_v)
        x0, _ = pm.equilibrium(p, member.x_p, member.load)
    except ValueError as exc:
        raise SpecError(f"{member.label()}: {exc}", where) from None
    return p, x0


# --------------------------------------------------------------------------- linear predictions


_CX = np.zeros((2, 5))
_CX[0, 0] = 1.0
_CX[1, 2], _CX[1, 3] = 1.0, -1.0


def _open_loop(lin, w: float) -> tuple[np.ndarray, np.ndarray]:
    """State phasors per volt and per newton of ``d`` (= −F_d) of a linearization at ``jω``."""
    m = 1j * w * np.eye(5) - lin.A
    return np.linalg.solve(m, lin.B[:, 0]), np.linalg.solve(m, -lin.E[:, 0])


def _plan(lin, w: float, exp: Experiment) -> dict:
    """Excitation amplitude (``e`` in V, ``d`` in N) of both experiments keeping the predicted
    amplitudes within the limits, and the predicted ``|x_p|``, ``|P_L|`` they give."""
    su, sd = _open_loop(lin, w)
    gx = su[0]
    # voltage experiment: u = e − Kp x, x = gx u (per volt of e)
    st_e = su / (1.0 + exp.Kp * gx)
    # force experiment: u = −Kp x (per newton of d)
    st_d = sd + su * (-exp.Kp * sd[0] / (1.0 + exp.Kp * gx))
    u_e = 1.0 / (1.0 + exp.Kp * gx)
    u_d = -exp.Kp * sd[0] / (1.0 + exp.Kp * gx)
    out = {}
    for kind, st, u, cap in (("u", st_e, u_e, math.inf), ("d", st_d, u_d, exp.force_amplitude)):
        xa, pa, va = abs(st[0]), abs(st[2] - st[3]), abs(st[4])
        a = min(cap, exp.x_amplitude / max(xa, 1e-300), exp.pressure_amplitude / max(pa, 1e-300),
                exp.spool_amplitude / max(va, 1e-300), exp.voltage_amplitude / max(abs(u), 1e-300))
        out[kind] = (float(a), float(a * xa), float(a * pa))
    return out


def _periods(w: float, exp: Experiment, x_amp: float, p_amp: float, noise: tuple) -> int:
    """Whole periods recorded: at least ``exp.record`` long and, with noise, long enough for
    ``exp.noise_error`` on both outputs; at most ``exp.max_record`` (but one period)."""
    period = 2.0 * math.pi / w
    need = exp.record
    for sd, amp in zip(noise, (x_amp, p_amp)):
        if sd > 0 and amp > 0:
            need = max(need, (2.0 * sd / (amp * exp.noise_error)) ** 2 / exp.sample_rate)
    n = math.ceil(need / period - 1e-9)
    return max(1, min(n, math.floor(exp.max_record / period + 1e-9)))


def _settle_time(lin, exp: Experiment) -> float:
    """Nine time constants of the slowest decaying mode of the loop (the neutral pressure mode excluded)."""
    acl = lin.A - exp.Kp * np.outer(lin.B[:, 0], _CX[0])
    lam = np.linalg.eigvals(acl)
    scale = max(1.0, float(np.max(np.abs(lam))))
    moving = lam[np.abs(lam) > 1e-9 * scale]
    if np.any(moving.real >= 0):
        raise SpecError(f"the position loop with Kp = {exp.Kp:g} V/m does not hold this member "
                        f"(closed-loop eigenvalue {moving[np.argmax(moving.real)]:.4g})", "experiment.Kp")
    return 9.0 / float(np.min(-moving.real))


def jacobian_channels(spec, members: Sequence[MeasureMember], omega) -> dict:
    """The four channels of the model's own linearization (Jacobian at each member's rest state).

    Returns
    -------
    dict
        Channel → complex array ``(len(members), len(omega))``.
    """
    base = _base_params(spec)
    omega = np.asarray(omega, dtype=float)
    out = {c: np.empty((len(members), len(omega)), complex) for c in CHANNELS}
    for i, m in enumerate(members):
        p, _ = _member_params(base, m)
        lin = pm.linearize(p, m.x_p, m.load)
        for j, w in enumerate(omega):
            su, sd = _open_loop(lin, w)
            out["Px"][i, j], out["Pp"][i, j] = su[0], su[2] - su[3]
            out["Pdx"][i, j], out["Pdp"][i, j] = sd[0], sd[2] - sd[3]
    return out


def linear_channels(spec, members: Sequence[MeasureMember], omega, scenario: str | None = None) -> dict:
    """The four channels of the spec's linear model (:data:`CHANNEL_EXPRESSIONS`) for the members.

    Each member's ``M``, ``b``, ``tau_v`` and ``V1o = V10 + A x_p`` are put into the spec's
    family (scenario ``scenario``, default the nominal one: the centred valve of Table I);
    evaluated with :func:`qftopt.evaluate.response.frequency_response`.

    Returns
    -------
    dict
        Channel → complex array ``(len(members), len(omega))``.
    """
    from qftopt.evaluate.response import frequency_response
    from qftopt.expressions import expr as ex
    from qftopt.spec.members import from_uncertain

    base = _base_params(spec)
    scenario = (spec.nominal_scenario or "") if scenario is None else scenario
    table = {}
    for name, vals in (("M", [m.M for m in members]), ("b", [m.b for m in members]),
                       ("tau_v", [m.tau_v for m in members]),
                       ("V1o", [base.V10 + base.A * m.x_p for m in members])):
        p = spec.parameters.get(name)
        if p is not None and p.kind is ParameterKind.UNCERTAIN:
            table[name] = np.asarray(vals, dtype=float)
    family = from_uncertain(spec, scenario, table, "measured")
    nodes = {c: ex.parse(text, f"channel {c}") for c, text in CHANNEL_EXPRESSIONS.items()}
    design = next(iter(spec.reference_designs.values()), {})
    return frequency_response(spec, family, design, nodes, np.asarray(omega, dtype=float))


def relative_errors(points: Sequence[Point], reference: Mapping, members: Sequence[str], omega) -> dict:
    """``|H_measured / H_reference − 1|`` per channel, as arrays ``(len(members), len(omega))``.

    Parameters
    ----------
    points : sequence of Point
    reference : mapping
        Channel → complex array ``(len(members), len(omega))`` (:func:`linear_channels`).
    members : sequence of str
        The members' labels, in the reference's row order.
    omega : array
        The reference's frequencies.
    """
    row = {m: i for i, m in enumerate(members)}
    col = {float(w): j for j, w in enumerate(np.asarray(omega, dtype=float))}
    out = {c: np.full(np.shape(reference[c]), np.nan) for c in CHANNELS}
    for pt in points:
        i, j = row.get(pt.member), col.get(float(pt.omega))
        if i is None or j is None:
            continue
        for c in CHANNELS:
            out[c][i, j] = abs(pt.values[c] / reference[c][i, j] - 1.0)
    return out


# --------------------------------------------------------------------------- one record


def _fit(t: np.ndarray, w: float, signals: Sequence[np.ndarray]) -> tuple[list, list]:
    """Least-squares first harmonic (complex phasor ``c − j s`` of ``c cos ωt + s sin ωt``) and the
    distortion (rms of harmonics 2..3 over the first) of each signal; a constant and a linear
    trend are fitted alongside."""
    tau = (t - t.mean()) / max(t[-1] - t[0], 1e-300)
    cols = [np.ones_like(t), tau]
    for k in range(1, _HARMONICS + 1):
        cols += [np.cos(k * w * t), np.sin(k * w * t)]
    reg = np.column_stack(cols)
    # normal equations: the columns are nearly orthogonal over whole periods (condition ~ 10)
    coef = np.linalg.solve(reg.T @ reg, reg.T @ np.column_stack(signals))
    ph = [complex(coef[2, i], -coef[3, i]) for i in range(len(signals))]
    dist = []
    for i in range(len(signals)):
        h1 = math.hypot(coef[2, i], coef[3, i])
        hk = math.sqrt(float(np.sum(coef[4:, i] ** 2)))
        dist.append(hk / h1 if h1 > 0 else 0.0)
    return ph, dist


def _record(job: dict) -> dict:
    """One stepped-sine record: simulate, sample, add noise, fit the first harmonics."""
    tic = time.perf_counter()
    p, x0, w, kind, a, exp = job["params"], job["x0"], job["omega"], job["kind"], job["amplitude"], job["experiment"]
    load, kp = job["load"], exp.Kp
    period = 2.0 * math.pi / w
    n_per = job["periods"]
    t0 = job["settle"]
    t1 = t0 + n_per * period
    ns = max(64, int(round(n_per * period * exp.sample_rate)))
    ts = t0 + np.arange(ns) * (n_per * period / ns)

    if kind == "u":
        def rhs(t, y):
            return pm.derivatives(t, x0 + y, a * math.cos(w * t) - kp * y[0], load, p)
    else:
        def rhs(t, y):
            return pm.derivatives(t, x0 + y, -kp * y[0], load - a * math.cos(w * t), p)

    atol = np.array([1e-12, 1e-10, 1e-4, 1e-4, 1e-14])
    sol = solve_ivp(rhs, (0.0, t1), np.zeros(5), method="LSODA", t_eval=ts, rtol=exp.rtol, atol=atol,
                    max_step=period / 4.0)
    if sol.status < 0 or sol.y.shape[1] != ns:
        raise RuntimeError(f"integration failed at omega = {w:g} rad/s: {sol.message}")
    y = sol.y
    x, pl = y[0], y[2] - y[3]
    e = a * np.cos(w * ts)
    u = (e if kind == "u" else 0.0) - kp * x
    d = e if kind == "d" else np.zeros_like(ts)
    rng = np.random.default_rng(job["seed"])
    sx, sp = job["noise"]
    xm = x + rng.normal(0.0, sx, ns) if sx > 0 else x
    pm_ = pl + rng.normal(0.0, sp, ns) if sp > 0 else pl
    (ux, dx, xx, px, _, _), dist = _fit(ts, w, [u, d, xm, pm_, x, pl])
    dist_x, dist_p = dist[4], dist[5]
    spool = float(np.max(np.abs(y[4])))
    return {"u": ux, "d": dx, "x": xx, "P_L": px, "distortion": max(dist_x, dist_p), "spool_peak": spool,
            "saturated": bool(np.max(np.abs(p.kv * u)) >= p.xv_max), "record_s": t1 - t0, "periods": n_per,
            "simulated_s": t1, "seconds": time.perf_counter() - tic}


def _cost(job: dict) -> float:
    """Rough computing time of a record (s), to hand out the long ones first."""
    t = job["settle"] + job["periods"] * 2 * math.pi / job["omega"]
    return t * (job["omega"] / 1700.0 + 0.009)


# --------------------------------------------------------------------------- measurement


def _noise_std(noise) -> tuple[float, float]:
    if noise is None:
        return 0.0, 0.0
    if not isinstance(noise, Mapping):
        raise SpecError(f"expected a mapping {{'x': m, 'P_L': Pa}} or None, got {noise!r}", "noise")
    unknown = set(noise) - {"x", "P_L"}
    if unknown:
        raise SpecError(f"unknown noise key {sorted(unknown)[0]!r}; keys: x (m), P_L (Pa)", "noise")
    out = []
    for key in ("x", "P_L"):
        v = float(noise.get(key, 0.0))
        if not (math.isfinite(v) and v >= 0):
            raise SpecError(f"expected a standard deviation >= 0, got {v!r}", f"noise.{key}")
        out.append(v)
    return out[0], out[1]


def measure_points(spec, members: Sequence[MeasureMember] | None = None, omega=None,
                   noise: Mapping | None = DEFAULT_NOISE, seed: int = 0, experiment: Experiment | None = None,
                   workers: int | None = None, quiet: bool = False) -> list[Point]:
    """Stepped-sine measurements of the nonlinear servo; one :class:`Point` per member and frequency.

    Parameters
    ----------
    spec : Spec
        A spec with a ``simulation:`` section (its model parameters, e.g. ``Ps = 5e5`` Pa
        absolute, are the plant measured) and the family's parameters (mass range, nominals).
    members : sequence of MeasureMember, optional
        Default :func:`default_members`.
    omega : array_like, optional
        Frequencies, rad/s (default :func:`default_omega`, 12 per decade over the spec's ranges).
    noise : mapping or None
        Standard deviations of white Gaussian noise added to each sample of the position
        (``x``, m) and the load pressure (``P_L``, Pa); ``None``: noise-free.
    seed : int
        Seed of the noise: record ``k`` (in the order member, frequency, voltage/force
        experiment) draws from ``numpy.random.default_rng`` of the ``k``-th child of
        ``numpy.random.SeedSequence(seed)``. The result does not depend on ``workers``.
    experiment : Experiment, optional
        Loop gain, sampling, amplitude limits (default :class:`Experiment`).
    workers : int, optional
        Worker processes (:func:`qftopt.common.workers.fork_map`; default one per core).
    quiet : bool
        No progress bar (it is shown on stderr only when that is a terminal).

    Returns
    -------
    list of Point
        Members in the given order, frequencies ascending within each.

    Raises
    ------
    SpecError
        If the spec has no ``simulation:`` section, a member cannot be held at rest, the loop
        does not hold a member, or a setting is invalid.
    """
    exp = (experiment or Experiment()).validate()
    base = _base_params(spec)
    members = list(default_members(spec) if members is None else members)
    if not members:
        raise SpecError("no members to measure", "members")
    omega = default_omega(spec) if omega is None else np.asarray(omega, dtype=float).ravel()
    if omega.size == 0 or not np.all(np.isfinite(omega)) or np.any(omega <= 0) or np.any(np.diff(omega) <= 0):
        raise SpecError("expected positive, increasing frequencies (rad/s)", "omega")
    sx, sp = _noise_std(noise)
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SpecError(f"expected a whole number >= 0, got {seed!r}", "seed")
    labels = member_labels(spec, members)
    if len(set(labels)) != len(labels):
        raise SpecError("two members have the same label (the same position, mass and load)", "members")

    jobs = []
    for i, m in enumerate(members):
        p, x0 = _member_params(base, m)
        lin = pm.linearize(p, m.x_p, m.load)
        settle = _settle_time(lin, exp) if exp.settle is None else exp.settle
        for j, w in enumerate(omega):
            plan = _plan(lin, float(w), exp)
            for kind in ("u", "d"):
                a, xa, pa = plan[kind]
                jobs.append({"member": i, "index": j, "params": p, "x0": x0, "omega": float(w), "kind": kind,
                             "amplitude": a, "experiment": exp, "settle": settle, "load": m.load,
                             "noise": (sx, sp), "periods": _periods(float(w), exp, xa, pa, (sx, sp))})
    for job, child in zip(jobs, np.random.SeedSequence(int(seed)).spawn(len(jobs))):
        job["seed"] = child
    order = sorted(range(len(jobs)), key=lambda k: -_cost(jobs[k]))
    bar = progress(range(len(jobs)), "measure", total=len(jobs), unit="record", quiet=quiet)
    done = fork_map(lambda k: _record(jobs[k]), order, workers,
                    each=(lambda i: bar.update(1)) if hasattr(bar, "update") else None)
    if hasattr(bar, "close"):
        bar.close()
    results = [None] * len(jobs)
    for k, r in zip(order, done):
        results[k] = r

    points = []
    for k in range(0, len(jobs), 2):
        ja, jb = jobs[k], jobs[k + 1]
        ra, rb = results[k], results[k + 1]
        y = np.array([[ra["x"], rb["x"]], [ra["P_L"], rb["P_L"]]])
        uu = np.array([[ra["u"], rb["u"]], [ra["d"], rb["d"]]])
        h = y @ np.linalg.inv(uu)
        if any(r["saturated"] for r in (ra, rb)):
            raise SpecError(f"{labels[ja['member']]}: the spool command reached its limit at "
                            f"{ja['omega']:g} rad/s; lower the amplitude limits", "experiment")
        points.append(Point(
            member=labels[ja["member"]], omega=ja["omega"],
            values={"Px": complex(h[0, 0]), "Pp": complex(h[1, 0]), "Pdx": complex(h[0, 1]), "Pdp": complex(h[1, 1])},
            amplitudes={"e": ja["amplitude"], "d": jb["amplitude"]},
            signals={"u": (abs(ra["u"]), abs(rb["u"])), "x": (abs(ra["x"]), abs(rb["x"])),
                     "P_L": (abs(ra["P_L"]), abs(rb["P_L"])), "d": (abs(ra["d"]), abs(rb["d"])),
                     "record_s": (ra["record_s"], rb["record_s"]), "simulated_s": (ra["simulated_s"], rb["simulated_s"])},
            distortion=max(ra["distortion"], rb["distortion"]), spool_peak=max(ra["spool_peak"], rb["spool_peak"]),
            seconds=ra["seconds"] + rb["seconds"]))
    return points


def member_labels(spec, members: Sequence[MeasureMember]) -> list[str]:
    """The labels :func:`measure_points` gives the members (``b``, ``tau_v`` named when not the spec's nominal).

    Parameters
    ----------
    spec : Spec
    members : sequence of MeasureMember

    Returns
    -------
    list of str
    """
    base = _base_params(spec)
    b_nom = _spec_value(spec, "b", "nominal", base.b)
    tv_nom = _spec_value(spec, "tau_v", "nominal", base.tau_v)
    return [m.label(b_nom, tv_nom) for m in members]


def rows(points: Iterable[Point]) -> dict:
    """The rows of measured points, per channel.

    Parameters
    ----------
    points : iterable of Point

    Returns
    -------
    dict
        Channel → list of ``(member, omega, real, imag)``.
    """
    out: dict = {c: [] for c in CHANNELS}
    for pt in points:
        for c in CHANNELS:
            v = pt.values[c]
            out[c].append((pt.member, float(pt.omega), float(v.real), float(v.imag)))
    return out


def measure(spec, members: Sequence[MeasureMember] | None = None, omega=None,
            noise: Mapping | None = DEFAULT_NOISE, seed: int = 0, experiment: Experiment | None = None,
            workers: int | None = None, quiet: bool = False) -> dict:
    """Measured frequency responses of the nonlinear servo, as rows for FRD files.

    The parameters are those of :func:`measure_points`; deterministic for a fixed ``seed``.

    Returns
    -------
    dict
        Channel (``Px``, ``Pp``, ``Pdx``, ``Pdp``) → list of rows ``(member, omega, real,
        imag)``: ``member`` the label (``xp-0.10_M2.01_centred``), ``omega`` in rad/s
        ascending within each member, the response ``real + j imag`` in SI units
        (:data:`CHANNEL_UNITS`).
    """
    return rows(measure_points(spec, members, omega, noise, seed, experiment, workers, quiet))


# --------------------------------------------------------------------------- files


def csv_header(channel: str, command: str | Sequence[str] | None = None, noise: Mapping | None = DEFAULT_NOISE,
               seed: int = 0, experiment: Experiment | None = None) -> str:
    """The ``#`` comment lines at the top of a channel's CSV file: how it was generated.

    Parameters
    ----------
    channel : str
        One of :data:`CHANNELS`.
    command : str or sequence of str, optional
        The command that generated the file.
    noise, seed, experiment
        As given to :func:`measure`.

    Returns
    -------
    str
        Three lines, each starting with ``#``: the channel, its unit and linear model, the
        command; the loop, force sign, fit, sampling, noise and seed; the amplitude limits.
    """
    exp = experiment or Experiment()
    sx, sp = _noise_std(noise)
    if command is not None and not isinstance(command, str):
        command = shlex.join(list(command))
    settle = "9 slowest-mode time constants" if exp.settle is None else f"{exp.settle:g} s"
    lines = [
        f"# {channel} = {CHANNEL_TEXT[channel]} [{CHANNEL_UNITS[channel]}], open loop, linear model "
        f"{CHANNEL_EXPRESSIONS[channel]}; simulated stepped-sine measurement of the nonlinear servo, eq. (1)-(2)"
        + (f"; generated by: {command}" if command else ""),
        f"# loop u = e - {exp.Kp:g} V/m * (x_p - x_p0); d = force on the load towards +x_p (= -F_d of eq. (1)); "
        f"first harmonic fitted over whole periods after a settle of {settle}, record >= {exp.record:g} s, "
        f"{exp.sample_rate:g} samples/s; noise: Gaussian, sd {sx:g} m on x_p, {sp:g} Pa on P_L, "
        f"numpy default_rng, seed {seed}",
        f"# amplitudes per frequency: largest with predicted |x_p| <= {exp.x_amplitude:g} m, "
        f"|P_L| <= {exp.pressure_amplitude:g} Pa, |x_v| <= {exp.spool_amplitude:g} m, "
        f"|u| <= {exp.voltage_amplitude:g} V, |d| <= {exp.force_amplitude:g} N; record lengthened for "
        f"{100 * exp.noise_error:g} % rms noise error per harmonic, <= {exp.max_record:g} s",
    ]
    return "\n".join(lines) + "\n"


def write_csv(path: str, channel_rows: Sequence[tuple], header: str = "", protect: Iterable[str] = ()) -> str:
    """Write one channel's rows as ``member,omega,real,imag`` (atomically).

    Parameters
    ----------
    path : str
        The CSV file; missing folders are created.
    channel_rows : sequence of tuple
        ``(member, omega, real, imag)`` rows (one channel of :func:`measure`).
    header : str
        Comment lines (each starting with ``#``) written before the column names.
    protect : iterable of str
        Input files never to overwrite (the spec).

    Returns
    -------
    str
        The absolute path written.

    Raises
    ------
    OutputError
        If the file cannot be written (:func:`qftopt.common.output.write_text`).
    """
    for line in header.splitlines():
        if line and not line.startswith("#"):
            raise ValueError(f"header lines must start with '#': {line!r}")
    out = [header.rstrip("\n")] if header else []
    out.append(CSV_COLUMNS)
    for member, w, re_, im in channel_rows:
        if "," in str(member):
            raise ValueError(f"member label {member!r} contains a comma")
        out.append(f"{member},{w:.12g},{re_:.10g},{im:.10g}")
    return write_text(path, "\n".join(out) + "\n", protect)


def read_csv(path: str) -> list[tuple]:
    """Read a CSV written by :func:`write_csv`.

    Parameters
    ----------
    path : str

    Returns
    -------
    list of tuple
        Rows ``(member, omega, real, imag)``; ``#`` lines and the column names are skipped.
    """
    out = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line or line.startswith("#") or line == CSV_COLUMNS:
                continue
            member, w, re_, im = line.split(",")
            out.append((member, float(w), float(re_), float(im)))
    return out
