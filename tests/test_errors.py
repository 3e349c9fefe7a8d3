"""Bad input: one clear SpecError naming the file, the key path and what was expected."""

import os
import subprocess
import sys

import pytest
import yaml

import qftopt
from qftopt.errors import SpecError


def load_error(data):
    with pytest.raises(SpecError) as info:
        qftopt.load_spec(data)
    return info.value


def test_yaml_syntax_error_gives_file_and_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("parameters:\n  A: 1\n  B: [1, 2\nblocks: {}\n")
    err = load_error(str(bad))
    assert err.file == str(bad) and err.line is not None
    assert "YAML syntax error" in str(err)


def test_unknown_key_suggests_the_closest(raw):
    raw["tunables"]["Kp"]["mx"] = 100
    err = load_error(raw)
    assert err.path == "tunables.Kp.mx"
    assert "did you mean 'max'" in str(err)


def test_unknown_top_level_key(raw):
    raw["spec"] = raw.pop("specs")
    err = load_error(raw)
    assert err.path == "spec" and "did you mean 'specs'" in str(err)


def test_missing_key(raw):
    del raw["specs"][1]["bound"]
    err = load_error(raw)
    assert err.path == "specs[1]" and "bound" in str(err)


def test_wrong_type(raw):
    raw["tunables"] = [1, 2]
    err = load_error(raw)
    assert err.path == "tunables" and "mapping" in str(err)


def test_min_greater_than_max(raw):
    raw["parameters"]["M"] = {"min": 2.01, "nominal": 1.91, "max": 1.81}
    err = load_error(raw)
    assert err.path == "parameters.M" and "greater than max" in str(err)


def test_nominal_outside_range(raw):
    raw["parameters"]["b"]["nominal"] = 90
    err = load_error(raw)
    assert err.path == "parameters.b.nominal" and "outside" in str(err)


@pytest.mark.parametrize("omega, path", [
    ({"min": 0, "max": 10}, "specs[0].omega.min"),
    ({"min": -1, "max": 10}, "specs[0].omega.min"),
    ({"min": 10, "max": 10}, "specs[0].omega"),
    ({"min": 100, "max": 10}, "specs[0].omega"),
    ([], "specs[0].omega"),
])
def test_bad_frequency_range(raw, omega, path):
    raw["specs"][0]["omega"] = omega
    err = load_error(raw)
    assert err.path == path


def test_unknown_name_lists_the_known_ones(raw):
    raw["blocks"]["Gc"] = "(Kp*s + Kii)/s"
    err = load_error(raw)
    assert err.path == "blocks.Gc"
    assert "Kii" in str(err) and "Ki" in str(err) and "known" in str(err)


def test_expression_not_rational(raw):
    raw["blocks"]["H"] = "K_PL*sin(s*tau_HP)"
    err = load_error(raw)
    assert err.path == "blocks.H" and "rational" in str(err)


def test_a_delay_may_not_depend_on_a_tunable(raw):
    raw["blocks"]["H"] = "K_PL*exp(-s*tau_HP)"
    err = load_error(raw)
    assert err.path == "blocks.H" and "depends on the tunable(s) ['tau_HP']" in str(err)


def test_design_value_outside_bounds(raw):
    raw["reference_designs"]["hand"]["Kp"] = 200
    err = load_error(raw)
    assert err.path == "reference_designs.hand.Kp" and "outside the bounds" in str(err)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), ".nan", "1e400"])
def test_non_finite_numbers(raw, value):
    raw["parameters"]["b"]["max"] = value
    err = load_error(raw)
    assert err.path.startswith("parameters.b.max")


def test_division_by_zero_at_a_sampled_point(raw):
    # An undamped factor with its pole at exactly 10 rad/s, a point of the 200/decade grid.
    raw["blocks"]["TD"] = "Gd/(1 + LO + LI)/(s**2 + 100)*100"
    spec = qftopt.load_spec(raw)
    with pytest.raises(SpecError) as info:
        qftopt.check(spec, spec.reference_designs["hand"])
    assert info.value.path == "specs[1].expr" and "not finite" in str(info.value)


def test_cyclic_derived_parameters(raw):
    raw["parameters"]["V1o"] = "5.28e-4 - V2o"
    err = load_error(raw)
    assert "circular" in str(err)


def test_cyclic_blocks(raw):
    raw["blocks"]["G1"] = "G2*2"
    raw["blocks"]["G2"] = "G1/2"
    err = load_error(raw)
    assert "circular" in str(err) and err.path.startswith("blocks.")


def test_duplicate_spec_names(raw):
    raw["specs"][1]["name"] = raw["specs"][0]["name"]
    err = load_error(raw)
    assert err.path == "specs[1].name" and "duplicate" in str(err)


def test_bound_may_not_depend_on_parameters(raw):
    raw["specs"][0]["bound"] = "1.24*M"
    err = load_error(raw)
    assert err.path == "specs[0].bound"


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "qftopt.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("mutate", [
    lambda r: r["tunables"]["Kp"].update(mx=1),
    lambda r: r.update(specs="none"),
    lambda r: r["parameters"]["M"].update(min=3),
    lambda r: r["blocks"].update(G1="sqrt(s)"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, raw, mutate):
    mutate(raw)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(raw))
    before = path.read_bytes()
    proc = run_cli("check", str(path), "--design", "hand")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0]
    assert path.read_bytes() == before  # the input is untouched


def test_cli_unknown_design_and_bad_set(paper_spec):
    from conftest import PAPER
    proc = run_cli("check", PAPER, "--design", "handd")
    assert proc.returncode == 2 and "reference designs: hand" in proc.stderr
    proc = run_cli("check", PAPER, "--set", "Kp=20", "--set", "Ki=26", "--set", "K_PL=5e-6", "--set", "tau_HP=5")
    assert proc.returncode == 2 and "--set.tau_HP" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_refuses_to_overwrite_the_spec(tmp_path, raw):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(raw))
    before = path.read_bytes()
    proc = run_cli("check", str(path), "--design", "hand", "--json", str(path))
    assert proc.returncode == 2 and "refusing to overwrite" in proc.stderr
    assert path.read_bytes() == before


def _paper_with(tmp_path, extra: str):
    paper = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "specs", "paper.yaml")
    path = tmp_path / "hostile.yaml"
    with open(paper, encoding="utf-8") as fh:
        path.write_text(fh.read() + "\n" + extra + "\n", encoding="utf-8")
    return str(path)


def _exit(path):
    from qftopt.cli import main

    return main(["check", path, "--design", "hand"])


class _CountingList(list):
    """A list that counts how often it is walked (the loader's work, independent of the machine)."""

    walks = 0

    def __iter__(self):
        _CountingList.walks += 1
        return super().__iter__()


def test_an_alias_bomb_is_refused_fast(tmp_path, capsys):
    # Nine anchors, each a list of nine aliases of the one before (9^9 nodes expanded): YAML
    # aliases are shared objects, and every walk of the loader visits each object once.
    lines = ["bomb:", "  a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    code = _exit(_paper_with(tmp_path, "\n".join(lines)))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "bomb" in err
    # the same structure in Python: the check walks each of the 9 shared lists once, not 9^9 times
    from qftopt.spec.format import _check_unicode

    level = _CountingList(["x"] * 9)
    for _ in range(8):
        level = _CountingList([level] * 9)
    _CountingList.walks = 0
    _check_unicode({"bomb": level}, "")
    assert _CountingList.walks == 9


def test_deep_nesting_is_refused_fast(tmp_path, capsys):
    code = _exit(_paper_with(tmp_path, "deep: " + "[" * 5000 + "]" * 5000))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    # the check stops at the nesting limit: it walks MAX_NESTING lists of the 5000, not all
    from qftopt.spec.format import MAX_NESTING, _check_unicode

    deep = _CountingList()
    for _ in range(5000):
        deep = _CountingList([deep])
    _CountingList.walks = 0
    with pytest.raises(SpecError, match=f"nested deeper than {MAX_NESTING} levels"):
        _check_unicode({"deep": deep}, "")
    assert _CountingList.walks == MAX_NESTING


def test_nesting_under_a_known_key_is_refused_with_its_path(tmp_path, capsys):
    from qftopt.cli import main

    path = _paper_with(tmp_path, "")
    with open(path, encoding="utf-8") as fh:
        text = fh.read().replace("\ndescription: >", "\ndescription: " + "[" * 100 + "]" * 100
                                 + "\nold_description: >", 1)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    assert main(["check", path, "--design", "hand"]) == 2
    err = capsys.readouterr().err
    assert "nested deeper than 64 levels" in err and "description[0]" in err
