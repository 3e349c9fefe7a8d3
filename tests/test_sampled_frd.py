"""Measured data in a sampled loop: ``frd:`` blocks with ``sampled: true`` (the sampled plant's
response) or ``sampled: false`` (the continuous one, the hold applied).

The data are made here from the QFT Toolbox's example 12 plant ``k/((s + a)(s + b))`` at three
gains: sampled by python-control (``sample_system(ss(P), T, 'zoh')``), or its continuous response.
The same members posed by their model (scenarios) must get the same margins at the measured
frequencies (1e-6 dB), and the discrete Nyquist count on the data the model's verdict.
"""

import control
import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError

T = 0.003
GAINS = (1.0, 5.0, 10.0)
A, B = 2.0, 25.0
OMEGA = np.logspace(-2, np.log10(0.995 * np.pi / T), 400)
DESIGN = {"G_k": 4721.0, "G_z1": 0.9, "G_p1": 0.212}     # qftex12.m's controller for T = 0.003 s


def write_data(path, sampled: bool):
    rows = ["member,omega,real,imag"]
    for i, k in enumerate(GAINS):
        P = control.tf([k], np.polymul([1, A], [1, B]))
        if sampled:
            Pd = control.sample_system(control.ss(P), T, method="zoh")
            values = np.array([complex(np.squeeze(Pd(np.exp(1j * w * T)))) for w in OMEGA])
        else:
            values = np.array([complex(np.squeeze(P(1j * w))) for w in OMEGA])
        rows += [f"m{i},{float(w)!r},{float(v.real)!r},{float(v.imag)!r}" for w, v in zip(OMEGA, values)]
    path.write_text("\n".join(rows) + "\n")


def common(specs):
    return {"sampling_time": T,
            "controller": [{"name": "G", "structure": "z_gain_zero_pole", "zeros": 1, "poles": 1,
                            "k": {"min": 1, "max": 1.0e+6}}],
            "specs": specs, "objective": {"hf_gain": "G"}}


def measured_spec(tmp_path, sampled=True):
    write_data(tmp_path / "p.csv", sampled)
    data = common([{"name": "rs", "kind": "robust_stability", "bound": 1.2, "omega": {"min": 0.01, "max": 1040}},
                   {"name": "od", "kind": "output_disturbance", "bound": 0.5, "omega": {"min": 0.01, "max": 10}}])
    data.update({"blocks": {"Pm": {"frd": "p.csv", "sampled": sampled}, "L": "G*Pm"},
                 "loop": {"L": "L", "P": "Pm", "C": "G"}})
    path = tmp_path / "measured.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data))
    return qftopt.load_spec(str(path))


def model_spec(omega):
    data = common([{"name": "rs", "kind": "robust_stability", "bound": 1.2, "omega": [float(w) for w in omega]},
                   {"name": "od", "kind": "output_disturbance", "bound": 0.5,
                    "omega": [float(w) for w in omega if w <= 10]}])
    data.update({"parameters": {"a": A, "b": B}, "scenarios": {f"m{i}": {"k": k} for i, k in enumerate(GAINS)},
                 "blocks": {"P": "k/((s + a)*(s + b))", "L": "G*P"}, "loop": {"L": "L", "P": "P", "C": "G"},
                 "check": {"random_members": 0, "worst_case_search": False}})
    return qftopt.load_spec(data)


def test_sampled_data_give_the_models_loop_and_verdict(tmp_path):
    from qftopt.evaluate.response import frequency_response
    from qftopt.spec import members as mem

    spec = measured_spec(tmp_path)
    omega = np.array(spec.specs[0].omega.data)
    model = model_spec(omega)
    got = frequency_response(spec, mem.design_members(spec), DESIGN, {"T": spec.specs[0].expr}, omega)["T"]
    want = frequency_response(model, mem.design_members(model), DESIGN, {"T": model.specs[0].expr}, omega)["T"]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    rep, ref = qftopt.check(spec, DESIGN), qftopt.check(model, DESIGN)
    assert rep.stable and ref.stable and rep.verified == ref.verified
    loud = {**DESIGN, "G_k": 40 * DESIGN["G_k"]}
    assert not qftopt.check(spec, loud).stable
    assert not qftopt.check(model_spec(omega), loud).stable


def test_continuous_data_get_the_hold(tmp_path):
    from qftopt.evaluate.response import frequency_response
    from qftopt.spec import members as mem

    spec = measured_spec(tmp_path, sampled=False)
    fam = mem.design_members(spec)
    w = spec.specs[0].omega.data[::37]
    got = frequency_response(spec, fam, DESIGN, {"L": spec.loop["L"]}, np.array(w))["L"]
    zz = np.exp(1j * np.array(w) * T)
    G = DESIGN["G_k"] * (zz - DESIGN["G_z1"]) / (zz - DESIGN["G_p1"])
    hold = (1 - np.exp(-1j * np.array(w) * T)) / (1j * np.array(w) * T)
    for i, k in enumerate(GAINS):
        P = k / ((1j * np.array(w) + A) * (1j * np.array(w) + B))
        np.testing.assert_allclose(got[i], G * P * hold, rtol=1e-10)


def test_the_sampled_key_is_asked_for_and_checked(tmp_path):
    write_data(tmp_path / "p.csv", True)
    base = common([{"name": "rs", "kind": "robust_stability", "bound": 1.2, "omega": {"min": 0.01, "max": 1000}}])
    base["loop"] = {"L": "L", "P": "Pm", "C": "G"}
    import yaml

    for blocks, message in (({"Pm": {"frd": "p.csv"}, "L": "G*Pm"}, r"blocks\.Pm\.sampled: say whether"),
                            ({"Pm": {"frd": "p.csv", "sampled": True}, "L": "G*Pm/(s + 1)"},
                             r"blocks\.Pm\.sampled: the sampled data of Pm are the response of a whole path")):
        path = tmp_path / "x.yaml"
        path.write_text(yaml.safe_dump({**base, "blocks": blocks}))
        with pytest.raises(SpecError, match=message):
            qftopt.load_spec(str(path))
    continuous = {**base, "blocks": {"Pm": {"frd": "p.csv", "sampled": True}, "L": "G*Pm"},
                  "controller": [{"name": "G", "structure": "lead_lag"}]}
    continuous.pop("sampling_time")
    path.write_text(yaml.safe_dump(continuous))
    with pytest.raises(SpecError, match=r"blocks\.Pm\.sampled: sampled: says how measured data are sampled; it needs "
                                        "sampling_time"):
        qftopt.load_spec(str(path))
