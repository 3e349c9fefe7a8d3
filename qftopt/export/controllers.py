"""The controllers of a design as they run: difference equations in double precision.

Each controller block of a sampled spec (:attr:`~qftopt.spec.sampled.SampledLoop.controllers`)
is, for a design, a rational function of ``w`` (its discretization, :mod:`qftopt.spec.sampled`);
in ``z`` it is ``C(z) = (b₀ + b₁z⁻¹ + … + bₙz⁻ⁿ)/(1 + a₁z⁻¹ + … + aₙz⁻ⁿ)``: each w-plane root ``r``
is the z-plane root ``ζ = (1 + rT/2)/(1 − rT/2)`` by ``w − r = ((2/T) − r)(z − ζ)/(z + 1)`` (a zero at
``w = 2/T`` is ``−(4/T)/(z + 1)``: a delay), and every pole beyond the zeros leaves a zero at
``z = −1``. The difference equation is

    u[k] = b₀e[k] + b₁e[k−1] + … + bₙe[k−n] − a₁u[k−1] − … − aₙu[k−n],

run in direct form II transposed (``n`` states). A continuous spec's controllers are discretized
here for export only, by python-control's ``sample_system`` (the sampled loop is then not the
one the checker verified, and the export says so).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qftopt.errors import SpecError
from qftopt.evaluate.hold import z_coefficients
from qftopt.evaluate.response import transfer_functions
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem


@dataclass(frozen=True)
class DiscreteController:
    """One controller block as a difference equation.

    Attributes
    ----------
    name : str
        The block.
    sampling_time : float
        ``T`` (s).
    b, a : tuple of float
        Coefficients of ``z⁻⁰ … z⁻ⁿ`` of the numerator and the denominator (``a[0] = 1``).
    method : str
        How it was obtained (``tustin``, ``prewarp at 10 rad/s``, ``written in z``).
    verified : bool
        Whether the sampled loop with this controller is the one the checker judged (a sampled
        spec), or the controller was discretized after a continuous design.
    """

    name: str
    sampling_time: float
    b: tuple
    a: tuple
    method: str
    verified: bool = True
    notes: tuple = field(default=())

    @property
    def order(self) -> int:
        """``n``: the states of the difference equation."""
        return len(self.a) - 1

    def to_dict(self) -> dict:
        """Plain data (the JSON export)."""
        return {"name": self.name, "sampling_time": self.sampling_time, "method": self.method,
                "b": list(self.b), "a": list(self.a), "order": self.order, "verified_sampled_loop": self.verified,
                "difference_equation": self.equation(), "notes": list(self.notes)}

    def equation(self, e: str = "e", u: str = "u") -> str:
        """The difference equation in words: ``u[k] = b0*e[k] + … − a1*u[k-1] …`` (coefficients 17 digits)."""
        terms = [(c, f"{e}[k{'-' + str(i) if i else ''}]") for i, c in enumerate(self.b) if c != 0]
        terms += [(-c, f"{u}[k-{i}]") for i, c in enumerate(self.a) if i and c != 0]
        if not terms:
            return f"{u}[k] = 0"
        text = "".join(f"{' - ' if c < 0 else ' + '}{abs(c)!r}*{x}" for c, x in terms)
        return f"{u}[k] = " + (text[3:] if text.startswith(" + ") else "-" + text[3:])

    def to_control(self):
        """``control.TransferFunction(b, a, dt=T)`` (python-control)."""
        import control

        return control.TransferFunction(list(self.b), list(self.a), self.sampling_time)


def discrete_controllers(spec, design: dict, sampling_time: float | None = None,
                         method: str = "tustin", prewarp: float | None = None) -> dict:
    """Every controller block of a design as a :class:`DiscreteController`.

    Parameters
    ----------
    spec : Spec
    design : dict
        Tunable → value.
    sampling_time : float, optional
        For a continuous spec only: discretize its controller blocks (``loop.C``, or every block
        of tunables and ``s``) at this ``T`` with ``method`` (``tustin``, ``zoh``, ``matched``;
        ``prewarp`` rad/s for tustin), after the fact.

    Returns
    -------
    dict
        Block name → DiscreteController, in the spec's order.

    Raises
    ------
    SpecError
        A continuous spec without ``sampling_time``, or a sampled spec with one.
    """
    design = spec.validate_design(design)
    if spec.sampled is not None:
        if sampling_time is not None and sampling_time != spec.sampled.sampling_time:
            raise SpecError(f"the spec is sampled at {spec.sampled.sampling_time:g} s; its controllers run at that "
                            "rate", "--sampling-time", file=spec.file)
        return _sampled(spec, design)
    if sampling_time is None:
        raise SpecError("a continuous spec: give the sampling time to discretize its controllers at "
                        "(--sampling-time T); a spec with sampling_time designs them as they will run",
                        "sampling_time", file=spec.file)
    return _after_the_fact(spec, design, sampling_time, method, prewarp)


def _sampled(spec, design: dict) -> dict:
    loop = spec.sampled
    T = loop.sampling_time
    nominal = mem.nominal(spec)
    forms = transfer_functions(spec, nominal, design, loop.controller_w, plane="w")
    out = {}
    for name, d in loop.controllers.items():
        if not _runs_in_the_loop(spec, name):
            continue
        k, zeros, poles = forms[name].member(0)
        try:
            b, a = z_coefficients(k, zeros, poles, T)
        except ValueError as exc:
            raise SpecError(f"the controller {name} cannot run as a difference equation: {exc}",
                            f"blocks.{name}", file=spec.file) from None
        notes = (f"computation delay of {loop.computation_delay} samples: apply u[k] to the actuator "
                 f"{loop.computation_delay} sampling instants after e[k] is sampled",) if loop.computation_delay else ()
        out[name] = DiscreteController(name, T, b, a, d.describe(), True, notes)
    return out


def _runs_in_the_loop(spec, name: str) -> bool:
    """A controller block to implement: one with tunables, or a fixed discrete block in ``loop.L``
    (a fixed block elsewhere, such as a discrete unit that routes a disturbance through the hold,
    describes the plant's side)."""

    if ex.reachable_names(spec.blocks[name], spec.blocks) & set(spec.tunables):
        return True
    text = spec.loop_text.get("L")
    return text is not None and name in ex.reachable_names(ex.parse(text), spec.blocks)


def _after_the_fact(spec, design: dict, T: float, method: str, prewarp: float | None) -> dict:
    import control

    from qftopt.evaluate.interop import controller_tf

    if not (np.isfinite(T) and T > 0):
        raise SpecError(f"expected a sampling time > 0 s, got {T:g}", "--sampling-time", file="<command line>")
    if method not in ("tustin", "zoh", "matched"):
        raise SpecError(f"expected tustin, zoh or matched, got {method!r}", "--discretization", file="<command line>")
    names = [spec.loop_text["C"]] if "C" in spec.loop and spec.loop_text["C"] in spec.blocks else [
        name for name, node in spec.blocks.items() if _controller_block(spec, name)]
    out = {}
    for name in names:
        sys_c = controller_tf(spec, design, name)
        kwargs = {"prewarp_frequency": prewarp} if prewarp is not None and method == "tustin" else {}
        sys_d = control.sample_system(sys_c, T, method="bilinear" if method == "tustin" else method, **kwargs)
        num = np.atleast_1d(np.squeeze(sys_d.num[0][0]))
        den = np.atleast_1d(np.squeeze(sys_d.den[0][0]))
        num = np.concatenate([np.zeros(len(den) - len(num)), num])
        b, a = num / den[0], den / den[0]
        what = method + (f" prewarped at {prewarp:g} rad/s" if kwargs else "")
        out[name] = DiscreteController(name, T, tuple(float(x) for x in b), tuple(float(x) for x in a),
                                       f"{what} (python-control sample_system)", False,
                                       ("designed continuous and discretized afterwards: the checker verified the "
                                        "continuous loop, not this sampled one (give the spec sampling_time to "
                                        "design it as it runs)",))
    return out


def _controller_block(spec, name: str) -> bool:
    """A block of tunables (and ``s``) only."""

    names = ex.reachable_names(spec.blocks[name], spec.blocks)
    return bool(names & set(spec.tunables)) and not names & (set(spec.parameters) | set(spec.measured))
