"""Controller structures written in ``z``, for sampled specs (``sampling_time``).

- ``z_gain_zero_pole``: ``k · Π(z − z_i) / ((z − 1)^I · Π(z − p_j))`` with real zeros and poles
  (tunables ``<prefix>k``, ``<prefix>z1``…, ``<prefix>p1``…; default bounds ``[−0.99, 0.999]``,
  inside the unit circle) and ``integrator`` poles at ``z = 1``; its high-frequency gain is
  ``|C(−1)| = k·Π(1 + z_i)/(2^I·Π(1 + p_j))``.
- ``z_pi``: the PI in incremental form, ``u_k = u_{k−1} + kp·(e_k − e_{k−1}) + ki·T·e_k``, that is
  ``C(z) = kp + ki·T·z/(z − 1)`` (a backward-difference integrator; ``ki`` in the units of a
  continuous PI's integral gain); its high-frequency gain is ``C(−1) = kp + ki·T/2``.

These blocks are discrete already: no discretization map applies (:mod:`qftopt.spec.sampled`).
"""

from __future__ import annotations

from typing import Mapping

from qftopt.errors import SpecError

ROOT_DEFAULT = {"min": -0.99, "max": 0.999}
"""Default bounds of a real zero or pole in the z-plane (inside the unit circle)."""


def expand(structure: str, builder, entry: Mapping, path: str, sampling_time: float | None) -> tuple:
    """Block text (in ``z``) and high-frequency-gain text of a structure written in ``z``.

    Parameters
    ----------
    structure : str
        ``z_gain_zero_pole`` or ``z_pi``.
    builder : qftopt.spec.structures._Builder
        Collects the entry's tunables.
    entry : mapping
        The ``controller`` entry.
    path : str
        Its key path (``controller[0]``).
    sampling_time : float or None
        The spec's sampling time (s).

    Raises
    ------
    SpecError
        Without ``sampling_time``.
    """
    from qftopt.spec.structures import _count, _gain

    if sampling_time is None:
        raise SpecError(f"a {structure} controller is written in z: it needs sampling_time", f"{path}.structure")
    if structure == "z_pi":
        kp, ki = _gain(builder, "kp"), _gain(builder, "ki")
        T = repr(float(sampling_time))
        return f"{kp} + {ki}*{T}*z/(z - 1)", f"({kp} + {ki}*{T}/2)"
    k = _gain(builder)
    num, den, hf_num, hf_den = [k], [], [k], []
    for i in range(1, _count(entry, "zeros", path) + 1):
        z = builder.add(f"z{i}", "zero", ROOT_DEFAULT, log_ok=False)
        num.append(f"(z - {z})")
        hf_num.append(f"(1 + {z})")
    for i in range(1, _count(entry, "poles", path) + 1):
        p = builder.add(f"p{i}", "pole", ROOT_DEFAULT, log_ok=False)
        den.append(f"(z - {p})")
        hf_den.append(f"(1 + {p})")
    integrator = _count(entry, "integrator", path, 0, 0, 3)
    if integrator:
        den.append("(z - 1)" if integrator == 1 else f"(z - 1)**{integrator}")
        hf_den.append(f"{2 ** integrator}")
    text = "*".join(num) + ("/(" + "*".join(den) + ")" if den else "")
    hf_text = "*".join(hf_num) + ("/(" + "*".join(hf_den) + ")" if hf_den else "")
    return text, hf_text
