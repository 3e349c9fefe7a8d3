"""Simulated FRD measurements of the nonlinear servo (`qftopt.servo.measure`, `qftopt measure`).

The measured channels are compared with the spec's linear model (`specs/paper.yaml`, centred
valve) evaluated by `qftopt.evaluate.response.frequency_response` with the member's values.
"""

import numpy as np
import pytest

import qftopt
from qftopt.cli.commands import main
from qftopt.evaluate.response import frequency_response
from qftopt.expressions import expr as ex
from qftopt.servo import measure as me
from qftopt.spec.members import from_uncertain

from conftest import PAPER

# The channels' linear model, written out here from eq. (1) and (4) with d = -F_d
# (the force towards +x_p): x = G1 G2 u + G2 d, A P_L = (M s^2 + b s) x - d.
LINEAR = {"Px": "G1*G2", "Pp": "G1*G2*(M*s**2 + b*s)/A", "Pdx": "G2", "Pdp": "(G2*(M*s**2 + b*s) - 1)/A"}
MEMBER = me.MeasureMember(x_p=-0.1, M=2.01, b=70.0, tau_v=4.2e-3)
OMEGA = np.array([1.0, 10.0, 45.0])
# Nonlinear vs linear without noise: at most 0.64 % over 0.1-1000 rad/s on the nominal member
# (docs/measurement.md); with the default noise each fitted harmonic is within ~1 % (1 sigma).
TOL_NOISE_FREE = 0.015
TOL_NOISY = 0.04


def linear_response(spec, member, omega):
    v1o = 2.64e-4 + 10.6e-4 * member.x_p
    family = from_uncertain(spec, "centred", {"M": np.array([member.M]), "b": np.array([member.b]),
                                              "tau_v": np.array([member.tau_v]), "V1o": np.array([v1o])}, "test")
    nodes = {c: ex.parse(t) for c, t in LINEAR.items()}
    out = frequency_response(spec, family, spec.reference_designs["hand"], nodes, omega)
    return {c: v[0] for c, v in out.items()}


def as_arrays(data):
    return {c: np.array([complex(r[2], r[3]) for r in rows]) for c, rows in data.items()}


@pytest.fixture(scope="module")
def spec():
    return qftopt.load_spec(PAPER)


@pytest.fixture(scope="module")
def noise_free(spec):
    return me.measure(spec, [MEMBER], OMEGA, noise=None)


def test_channels_match_the_linear_model_without_noise(spec, noise_free):
    ref = linear_response(spec, MEMBER, OMEGA)
    got = as_arrays(noise_free)
    for c in me.CHANNELS:
        assert [r[0] for r in noise_free[c]] == ["xp-0.10_M2.01_centred"] * 3
        assert [r[1] for r in noise_free[c]] == list(OMEGA)
        err = np.abs(got[c] / ref[c] - 1)
        assert np.all(err < TOL_NOISE_FREE), (c, err)


def test_channels_match_the_linear_model_with_noise(spec, noise_free):
    noisy = me.measure(spec, [MEMBER], OMEGA, noise={"x": 1e-6, "P_L": 100.0}, seed=3)
    ref = linear_response(spec, MEMBER, OMEGA)
    got, clean = as_arrays(noisy), as_arrays(noise_free)
    for c in me.CHANNELS:
        assert np.all(np.abs(got[c] / ref[c] - 1) < TOL_NOISY), c
    assert any(np.any(got[c] != clean[c]) for c in me.CHANNELS)  # the noise is there


def test_deterministic_for_a_seed_whatever_the_workers(spec):
    member = me.MeasureMember()
    runs = [me.measure(spec, [member], [10.0, 20.0], seed=7, workers=n) for n in (1, 2)]
    assert runs[0] == runs[1]
    assert me.measure(spec, [member], [10.0, 20.0], seed=8, workers=1) != runs[0]


def test_channels_rebuild_the_paper_loops(spec):
    # With the four channels the closed loops of the spec follow without its blocks:
    # T = Px Gc / (1 + Px Gc + Pp H), TD = (Pdx (1 + Pp H) - Px H Pdp) / (1 + Px Gc + Pp H),
    # i.e. the measured channels have the sign of the paper's (10) and (14).
    omega = np.logspace(-1, 3, 25)
    members = [me.MeasureMember(), MEMBER]
    ch = me.linear_channels(spec, members, omega)
    v1o = [2.64e-4 + 10.6e-4 * m.x_p for m in members]
    family = from_uncertain(spec, "centred", {"M": np.array([m.M for m in members]), "V1o": np.array(v1o)}, "t")
    blocks = {k: spec.blocks[k] for k in ("T", "TD", "Gc", "H")}
    ref = frequency_response(spec, family, spec.reference_designs["hand"], blocks, omega)
    gc, h = ref["Gc"], ref["H"]
    den = 1 + ch["Px"] * gc + ch["Pp"] * h
    np.testing.assert_allclose(ch["Px"] * gc / den, ref["T"], rtol=1e-9)
    np.testing.assert_allclose((ch["Pdx"] * (1 + ch["Pp"] * h) - ch["Px"] * h * ch["Pdp"]) / den, ref["TD"],
                               rtol=1e-9)


def test_member_labels_and_defaults(spec):
    members = me.default_members(spec)
    labels = [m.label(70.0, 4.2e-3) for m in members]
    assert labels[0] == "xp+0.00_M1.91_centred"
    assert "xp-0.10_M2.01_centred" in labels and "xp+0.10_M1.81_centred" in labels and len(labels) == 7
    assert me.MeasureMember(0.05, 1.9, 60.0, 4.2e-3, 20.0).label(70.0, 4.2e-3) == "xp+0.05_M1.90_b60_load+20N"
    w = me.default_omega(spec)
    assert w[0] == 0.1 and w[-1] == 1000.0 and len(w) == 49 and np.all(np.diff(w) > 0)


def test_bad_input_is_a_spec_error(spec, raw):
    with pytest.raises(qftopt.SpecError, match="noise"):
        me.measure(spec, [MEMBER], [1.0], noise={"x": -1.0})
    with pytest.raises(qftopt.SpecError, match="increasing"):
        me.measure(spec, [MEMBER], [10.0, 1.0])
    with pytest.raises(qftopt.SpecError, match="cannot be held"):
        me.measure(spec, [me.MeasureMember(load=400.0)], [1.0])
    raw.pop("simulation")
    with pytest.raises(qftopt.SpecError, match="simulation"):
        me.measure(qftopt.load_spec(raw), [MEMBER], [1.0])


class Proc:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def cli(capsys):
    def run(*args):
        code = main(["measure", PAPER, *args])
        out = capsys.readouterr()
        return Proc(code, out.out, out.err)

    return run


SMALL = ("--positions", "0", "--masses", "1.91", "--omega-min", "1", "--omega-max", "10", "--points-per-decade", "1")


def test_cli_writes_four_files_and_refuses_to_overwrite(tmp_path, cli):
    out = tmp_path / "frd"
    proc = cli("--out", str(out), *SMALL)
    assert proc.returncode == 0, proc.stderr
    for c in me.CHANNELS:
        text = (out / f"{c}.csv").read_text()
        lines = text.splitlines()
        assert lines[0].startswith("# ") and "generated by: qftopt measure" in lines[0]
        assert all(line.startswith("#") for line in lines[:3]) and "seed 0" in text and "100 Pa" in text
        assert lines[3] == "member,omega,real,imag"
        rows = me.read_csv(str(out / f"{c}.csv"))
        assert [(r[0], r[1]) for r in rows] == [("xp+0.00_M1.91_centred", 1.0), ("xp+0.00_M1.91_centred", 10.0)]
    before = {c: (out / f"{c}.csv").read_text() for c in me.CHANNELS}
    proc = cli("--out", str(out), *SMALL, "--seed", "1")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "exists; give --force" in proc.stderr
    assert {c: (out / f"{c}.csv").read_text() for c in me.CHANNELS} == before
    proc = cli("--out", str(out), *SMALL, "--seed", "1", "--force")
    assert proc.returncode == 0, proc.stderr
    assert (out / "Px.csv").read_text() != before["Px"]


def test_cli_refuses_before_any_work_when_one_file_exists(tmp_path, cli):
    (tmp_path / "Pdp.csv").write_text("keep\n")
    proc = cli("--out", str(tmp_path))  # the full default measurement, were it not refused
    assert proc.returncode == 2 and "Pdp.csv: exists" in proc.stderr
    assert (tmp_path / "Pdp.csv").read_text() == "keep\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Pdp.csv"]


def test_cli_bad_option_is_one_line_exit_2(tmp_path, cli):
    proc = cli("--out", str(tmp_path), "--noise-p", "-5")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--noise-p" in proc.stderr


@pytest.mark.slow
def test_nominal_member_over_the_whole_range_without_noise(spec):
    # 49 frequencies, 0.1-1000 rad/s: measured max 0.64 % (Px, Pp at 31.6 rad/s), ~45 s on 2 cores
    member = me.default_members(spec)[0]
    omega = me.default_omega(spec)
    points = me.measure_points(spec, [member], omega, noise=None)
    err = me.relative_errors(points, me.linear_channels(spec, [member], omega), [points[0].member], omega)
    for c in me.CHANNELS:
        assert np.nanmax(err[c]) < 0.01, c
    assert max(p.distortion for p in points) < 0.01
