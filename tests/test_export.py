"""Exported controllers (qftopt/export/) run the loop the checker verified.

Each export (C compiled with gcc, the Python class, ``control.TransferFunction(..., dt=T)``) closes
the loop in a time simulation on seeded random members, the plant sampled by python-control
(``sample_system(ss(P), T, 'zoh')``, independent of qftopt's hold equivalents); the sampled
outputs must equal the step response of the checker's discrete closed loop (its w-plane form,
in z) to 1e-9 of the response. The controllers are also compared with python-control's own
Tustin and prewarped maps of the continuous blocks.
"""

import ctypes
import json
import shutil
import subprocess

import control
import numpy as np
import pytest

import qftopt
from qftopt.evaluate.response import transfer_functions
from qftopt.export import discrete_controllers, export
from qftopt.evaluate.hold import z_coefficients
from qftopt.spec import members as mem

T = 0.002
STEPS = 400


def spec_dict(delay=0, discretization="tustin"):
    """A lead-lag on k/((s + a)(s + b)) at 500 Hz (the QFT Toolbox main example's plant)."""
    return {
        "sampling_time": T, "computation_delay": delay,
        "parameters": {"k": {"min": 1, "max": 10}, "a": {"min": 1, "max": 5}, "b": {"min": 20, "max": 30}},
        "controller": [{"name": "C", "structure": "lead_lag", "discretization": discretization,
                        "k": {"min": 1, "max": 1000}, "zero": {"min": 1, "max": 500}, "pole": {"min": 1, "max": 2000}}],
        "blocks": {"P": "k/((s + a)*(s + b))", "L": "C*P", "T": "L/(1 + L)"},
        "loop": {"L": "L", "P": "P", "C": "C"},
        "specs": [{"name": "rs", "kind": "upper", "expr": "T", "bound": 1.2, "omega": {"min": 0.1, "max": 1500}}],
        "objective": "C_k",
    }


DESIGN = {"C_k": 120.0, "C_z1": 40.0, "C_p1": 300.0}


def members(spec, n=3, seed=7):
    return mem.random_members(spec, n, seed)


def plant(member):
    """The member's plant, sampled by python-control (zoh on a state-space model)."""
    P = control.tf([member["k"]], np.polymul([1, member["a"]], [1, member["b"]]))
    return control.sample_system(control.ss(P), T, method="zoh")


def reference(spec, fam, i):
    """The step response of the checker's closed loop T for member i (its w-plane form, in z)."""
    node = spec.sampled.characteristic["T"]
    tf = transfer_functions(spec, fam.take([i]), DESIGN, {"T": node}, plane="w")["T"]
    b, a = z_coefficients(*tf.member(0), T)
    return control.forced_response(control.TransferFunction(list(b), list(a), T), np.arange(STEPS) * T,
                                   np.ones(STEPS)).outputs


def simulate(step, sysd, delay):
    """Unity feedback, a unit reference step: y[k] = C x[k], e = 1 − y, u = step(e), u applied ``delay`` samples later."""
    A, B, C = (np.asarray(m) for m in (sysd.A, sysd.B, sysd.C))
    x = np.zeros(A.shape[0])
    queue = [0.0] * delay
    out = []
    for _ in range(STEPS):
        y = float((C @ x)[0])
        out.append(y)
        queue.append(step(1.0 - y))
        x = A @ x + B[:, 0] * queue.pop(0)
    return np.array(out)


def c_step(tmp_path, source, name="C"):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    src = tmp_path / "ctrl.c"
    lib = tmp_path / "libctrl.so"
    src.write_text(source)
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)],
                   check=True)
    so = ctypes.CDLL(str(lib))
    n = source.split(f"qftopt_{name}_state")[0].rsplit("double s[", 1)[1].split("]")[0]

    class State(ctypes.Structure):
        _fields_ = [("s", ctypes.c_double * int(n))]

    state = State()
    getattr(so, f"qftopt_{name}_init")(ctypes.byref(state))
    fn = getattr(so, f"qftopt_{name}_step")
    fn.restype = ctypes.c_double
    fn.argtypes = [ctypes.POINTER(State), ctypes.c_double]
    return lambda e: fn(ctypes.byref(state), e)


def python_step(source, name="C"):
    scope: dict = {}
    exec(compile(source, "<export>", "exec"), scope)
    obj = scope[name]()
    return obj.step


@pytest.mark.parametrize("delay", [0, 1])
def test_every_export_runs_the_checkers_loop(tmp_path, delay):
    spec = qftopt.load_spec(spec_dict(delay))
    fam = members(spec)
    for i in range(len(fam)):
        sysd = plant(fam.member(i))
        ref = reference(spec, fam, i)
        scale = np.max(np.abs(ref))
        folder = tmp_path / f"member{i}"
        folder.mkdir()
        runs = {"c": simulate(c_step(folder, export(spec, DESIGN, "c")), sysd, delay),
                "python": simulate(python_step(export(spec, DESIGN, "python")), sysd, delay)}
        Cd = export(spec, DESIGN, "control")["C"]
        loop = control.feedback(Cd * sysd * control.TransferFunction([1], [1] + [0] * delay, T), 1)
        runs["control"] = control.forced_response(loop, np.arange(STEPS) * T, np.ones(STEPS)).outputs
        for name, y in runs.items():
            np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * scale, err_msg=f"{name}, member {i}")


def test_tustin_and_prewarp_match_python_control():
    for disc, kwargs in (("tustin", {}), ({"prewarp": 50.0}, {"prewarp_frequency": 50.0})):
        spec = qftopt.load_spec(spec_dict(discretization=disc))
        got = discrete_controllers(spec, DESIGN)["C"]
        cont = control.tf([DESIGN["C_k"] / DESIGN["C_z1"], DESIGN["C_k"]], [1 / DESIGN["C_p1"], 1])
        ref = control.sample_system(cont, T, method="bilinear", **kwargs)
        num, den = np.squeeze(ref.num[0][0]), np.squeeze(ref.den[0][0])
        np.testing.assert_allclose(got.b, num / den[0], rtol=1e-12)
        np.testing.assert_allclose(got.a, den / den[0], rtol=1e-12)
    w0 = 50.0   # prewarped: the discrete controller equals the continuous one at w0
    zz = np.exp(1j * w0 * T)
    c = discrete_controllers(qftopt.load_spec(spec_dict(discretization={"prewarp": w0})), DESIGN)["C"]
    value = np.polyval(c.b, zz) / np.polyval(c.a, zz)
    s = 1j * w0
    np.testing.assert_allclose(value, DESIGN["C_k"] * (s / DESIGN["C_z1"] + 1) / (s / DESIGN["C_p1"] + 1), rtol=1e-12)


def test_z_pi_is_the_incremental_pi():
    data = spec_dict()
    data["controller"] = [{"name": "C", "structure": "z_pi", "kp": {"min": 0, "max": 100}, "ki": {"min": 0, "max": 500}}]
    data["objective"] = "C_kp"
    spec = qftopt.load_spec(data)
    c = discrete_controllers(spec, {"C_kp": 3.0, "C_ki": 40.0})["C"]
    # u[k] = u[k-1] + kp (e[k] - e[k-1]) + ki T e[k]
    np.testing.assert_allclose(c.b, [3.0 + 40.0 * T, -3.0], rtol=1e-14)
    np.testing.assert_allclose(c.a, [1.0, -1.0], rtol=1e-14)


def _sequence():
    rng = np.random.default_rng(11)
    return np.concatenate([np.full(40, 5.0), rng.normal(size=60), np.full(40, -5.0), rng.normal(size=60)])


@pytest.mark.parametrize("anti_windup", ["back_calculation", "clamping"])
def test_c_and_python_agree_with_saturation(tmp_path, anti_windup):
    spec = qftopt.load_spec(spec_dict())
    c = c_step(tmp_path, export(spec, DESIGN, "c", limits=(-100, 100), anti_windup=anti_windup))
    p = python_step(export(spec, DESIGN, "python", limits=(-100, 100), anti_windup=anti_windup))
    e = _sequence()
    uc, up = np.array([c(x) for x in e]), np.array([p(x) for x in e])
    np.testing.assert_array_equal(uc, up)
    assert np.all(np.abs(uc) <= 100) and np.any(np.abs(uc) == 100)


def test_anti_windup_keeps_a_pi_from_winding_up():
    """A Tustin PI held at its limit by a constant error: without anti-windup its integral grows
    without bound; with either scheme its output leaves the limit as soon as the error changes sign."""
    data = spec_dict()
    data["controller"] = [{"name": "C", "structure": "pi", "kp": {"min": 0, "max": 100}, "ki": {"min": 0, "max": 500}}]
    data["objective"] = "C_kp"
    spec = qftopt.load_spec(data)
    design = {"C_kp": 2.0, "C_ki": 50.0}
    e = np.concatenate([np.full(500, 1.0), np.full(5, -1.0)])
    free = python_step(export(spec, design, "python"))
    raw = np.array([free(x) for x in e])
    assert raw[-1] > 10           # the plain integrator wound up: still far above the limit of 3
    for scheme in ("back_calculation", "clamping"):
        step = python_step(export(spec, design, "python", limits=(-3, 3), anti_windup=scheme))
        u = np.array([step(x) for x in e])
        assert np.all(u[20:500] == 3.0)    # at the limit once the integral has reached it
        assert u[-1] < 3.0, scheme


def test_json_export_and_the_command_line(tmp_path, capsys):
    spec = qftopt.load_spec(spec_dict())
    data = json.loads(export(spec, DESIGN, "json"))
    c = data["controllers"]["C"]
    assert c["verified_sampled_loop"] is True and c["sampling_time"] == T and c["order"] == 1
    result = {"design": DESIGN, "discrete_controllers": {"C": c}}
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result))
    from qftopt.cli import main

    assert main(["export", str(path), "--format", "python"]) == 0
    out = capsys.readouterr().out
    assert "class C:" in out and repr(c["b"][0]) in out
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["export", str(bad)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_continuous_result_is_discretized_after_the_fact_and_says_so():
    spec = qftopt.load_spec("specs/paper.yaml")
    out = discrete_controllers(spec, spec.reference_designs["hand"], sampling_time=1e-3)
    assert set(out) == {"Gc", "H"}
    assert all(not c.verified for c in out.values())
    assert "not this sampled one" in export(spec, spec.reference_designs["hand"], "c", sampling_time=1e-3)


def test_a_fixed_block_outside_the_loop_is_not_exported():
    """QFT Toolbox Example 12's ``V: z/z`` routes a disturbance through the hold; only G runs."""
    spec = qftopt.load_spec("specs/digital/qft-toolbox-ex12-3ms.yaml")
    design = spec.reference_designs["published"]   # G(z) = 4721(z − 0.9)/(z − 0.212), qftex12.m
    out = json.loads(export(spec, design, "json"))["controllers"]
    assert list(out) == ["G"]
    np.testing.assert_allclose(out["G"]["b"], [4721, -4721 * 0.9], rtol=1e-12)
    np.testing.assert_allclose(out["G"]["a"], [1, -0.212], rtol=1e-12)
