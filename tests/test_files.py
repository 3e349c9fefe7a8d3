"""Output files: `--json`, `--plots`, `--report` of check, solve, plot, report and
simulate create missing folders, write atomically, never write over the spec, and report an
unwritable path as one line on stderr with exit code 2.

Tests run as root in CI, where permission bits do not stop writes; unwritable paths are made
with a path under a regular file (``<tmp>/afile/out.json``) and with /proc.
"""

import os
import shutil
import stat
import subprocess
import sys
import textwrap

import pytest

from conftest import PAPER
from qftopt.common import output
from qftopt.cli import main
from qftopt.errors import OutputError

TINY = textwrap.dedent("""\
    name: tiny
    parameters:
      K: {min: 1, nominal: 2, max: 4}
      tau: {min: 0.05, nominal: 0.1, max: 0.2}
    tunables:
      Kp: {min: 0, max: 100, initial: 5}
      Ki: {min: 0, max: 100, initial: 5}
    blocks:
      P: K/(s*(tau*s + 1))
      C: (Kp*s + Ki)/s
      L: C*P
      T: L/(1 + L)
      S: 1/(1 + L)
      WS: 2*s/(s + 3)
    loop: {L: L, C: C, P: P}
    specs:
      - name: stability
        kind: upper
        expr: T
        bound: 1.3
        omega: {min: 0.1, max: 100, points_per_decade: 10}
      - name: sensitivity
        kind: upper
        expr: S
        bound: WS
        omega: {min: 0.1, max: 100, points_per_decade: 10}
    objective: Kp
    reference_designs:
      start: {Kp: 5, Ki: 5}
    check:
      random_members: 300
    """)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return str(path)


@pytest.fixture
def afile(tmp_path):
    path = tmp_path / "afile"
    path.write_text("not a folder\n")
    return str(path)


def _snapshot(path):
    st = os.stat(path)
    with open(path, "rb") as fh:
        return fh.read(), st.st_mtime_ns, st.st_size


def _one_line_error(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("qftopt: error:"), err
    return lines[0]


def _leftovers(folder):
    return [n for n in os.listdir(folder) if n.endswith(".tmp") or n.startswith(".")]


# ---------------------------------------------------------------- qftopt.common.output.write_text


def test_write_text_creates_nested_folders_with_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        target = tmp_path / "a" / "b" / "c" / "out.json"
        assert output.write_text(str(target), "{}\n") == str(target)
        assert target.read_text() == "{}\n"
        assert stat.S_IMODE(target.stat().st_mode) == 0o644
        os.umask(0o077)
        private = tmp_path / "p.txt"
        output.write_text(str(private), b"x")
        assert stat.S_IMODE(private.stat().st_mode) == 0o600
    finally:
        os.umask(old)
    assert _leftovers(target.parent) == []


def test_write_text_keeps_the_mode_of_the_file_it_replaces(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    os.chmod(target, 0o640)
    output.write_text(str(target), "new")
    assert target.read_text() == "new" and stat.S_IMODE(target.stat().st_mode) == 0o640


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()])
@pytest.mark.parametrize("where", ["os.replace", "os.fsync"])
@pytest.mark.parametrize("existing", [False, True])
def test_failure_while_writing_leaves_no_partial_or_temporary_file(tmp_path, monkeypatch, exc, where, existing):
    folder = tmp_path / "out"
    target = folder / "result.json"
    if existing:
        folder.mkdir()
        target.write_text("previous version\n")

    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(where, boom)
    expected = OutputError if isinstance(exc, OSError) else KeyboardInterrupt
    with pytest.raises(expected) as info:
        output.write_text(str(target), "x" * 100_000)
    monkeypatch.undo()
    if expected is OutputError:
        assert str(target) in str(info.value) and "No space left" in str(info.value)
    if existing:
        assert target.read_text() == "previous version\n"
        assert sorted(os.listdir(folder)) == ["result.json"]
    else:
        assert not target.exists()
        assert os.listdir(folder) == []  # the folder may be created, but holds nothing


def test_write_text_refuses_inputs_same_path_symlink_and_hard_link(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: x\n")
    before = _snapshot(spec)
    os.symlink(spec, tmp_path / "link.yaml")
    os.link(spec, tmp_path / "hard.yaml")
    for path in (spec, tmp_path / "sub" / ".." / "spec.yaml", tmp_path / "link.yaml", tmp_path / "hard.yaml"):
        with pytest.raises(OutputError, match="refusing to overwrite an input file"):
            output.write_text(str(path), "overwritten", protect=[str(spec)])
    assert _snapshot(spec) == before
    assert not (tmp_path / "sub").exists()
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("make", ["under_file", "proc_missing", "proc_self", "proc_file", "folder", "trailing_sep"])
def test_write_text_unwritable_paths_raise_output_error(tmp_path, afile, make):
    path = {
        "under_file": os.path.join(afile, "out.json"),
        "proc_missing": "/proc/qftopt-no-such-dir/out.json",
        "proc_self": "/proc/self/qftopt-out.json",
        "proc_file": "/proc/version",
        "folder": str(tmp_path),
        "trailing_sep": str(tmp_path / "newdir") + os.sep,
    }[make]
    with pytest.raises(OutputError) as info:
        output.write_text(path, "x")
    assert path in str(info.value)
    if make == "under_file":
        assert "is a file, not a folder" in str(info.value)
        assert open(afile).read() == "not a folder\n"
    assert not (tmp_path / "newdir").exists()


def test_check_output_path_for_folders(tmp_path, afile):
    assert output.check_output_path(str(tmp_path / "x" / "y"), folder=True) == str(tmp_path / "x" / "y")
    assert not (tmp_path / "x").exists()  # checking creates nothing
    with pytest.raises(OutputError, match="is a file, expected a folder"):
        output.check_output_path(afile, folder=True)
    with pytest.raises(OutputError, match="is a file, not a folder"):
        output.check_output_path(os.path.join(afile, "plots"), folder=True)


# ---------------------------------------------------------------- the command line


def test_check_json_nested_folders_and_spec_protection(tmp_path, tiny, afile, capsys):
    out = tmp_path / "n1" / "n2" / "n3" / "check.json"
    assert main(["check", tiny, "--design", "start", "--json", str(out)]) in (0, 1)
    assert '"specs"' in out.read_text()
    capsys.readouterr()
    before = _snapshot(tiny)
    assert main(["check", tiny, "--design", "start", "--json", tiny]) == 2
    assert "refusing to overwrite an input file" in _one_line_error(capsys)
    assert _snapshot(tiny) == before
    for bad in (os.path.join(afile, "out.json"), "/proc/self/qftopt.json"):
        assert main(["check", tiny, "--design", "start", "--json", bad]) == 2
        assert bad in _one_line_error(capsys)
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
@pytest.mark.filterwarnings("error::UserWarning")  # e.g. an empty legend on a view this spec lacks
def test_solve_writes_json_plots_report_into_new_nested_folders(tmp_path, tiny, capsys):
    js, plots, rep = tmp_path / "a" / "b" / "r.json", tmp_path / "p" / "q" / "r", tmp_path / "h" / "i" / "r.html"
    code = main(["solve", tiny, "--quiet", "--json", str(js), "--plots", str(plots), "--report", str(rep)])
    assert code == 0, capsys.readouterr().err
    assert '"design"' in js.read_text()
    assert rep.read_text().startswith("<!DOCTYPE html>")
    names = sorted(os.listdir(plots))
    assert "steps.png" in names and "steps.svg" in names and any(n.startswith("nichols_") for n in names)
    for folder in (js.parent, plots, rep.parent):
        assert _leftovers(folder) == []
    mode = stat.S_IMODE(js.stat().st_mode)
    assert mode == 0o666 & ~_current_umask()


def _current_umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("flag", ["--json", "--report"])
def test_solve_refuses_to_overwrite_the_spec(tiny, capsys, flag):
    before = _snapshot(tiny)
    assert main(["solve", tiny, "--quiet", flag, tiny]) == 2
    assert "refusing to overwrite an input file" in _one_line_error(capsys)
    assert _snapshot(tiny) == before


def test_solve_unwritable_outputs_exit_2(tmp_path, tiny, afile, capsys):
    before = _snapshot(tiny)
    for args in (["--json", os.path.join(afile, "deep", "out.json")],
                 ["--plots", afile],
                 ["--plots", tiny],
                 ["--report", os.path.join(afile, "r.html")]):
        assert main(["solve", tiny, "--quiet", *args]) == 2, args
        line = _one_line_error(capsys)
        assert args[1] in line, line
    assert _snapshot(tiny) == before
    assert open(afile).read() == "not a folder\n"
    assert _leftovers(tmp_path) == []


@pytest.mark.filterwarnings("error::UserWarning")  # e.g. an empty legend on a view this spec lacks
def test_plot_and_report_outputs(tmp_path, tiny, afile, capsys):
    out = tmp_path / "x" / "y"
    assert main(["plot", tiny, "--design", "start", "--out", str(out)]) in (0, 1)
    assert "steps.png" in os.listdir(out)
    page = tmp_path / "u" / "v" / "page.html"
    assert main(["report", tiny, "--design", "start", "--out", str(page)]) in (0, 1)
    assert page.read_text().startswith("<!DOCTYPE html>")
    capsys.readouterr()
    before = _snapshot(tiny)
    for argv in (["plot", tiny, "--design", "start", "--out", afile],
                 ["plot", tiny, "--design", "start", "--out", tiny],
                 ["plot", tiny, "--design", "start", "--out", os.path.join(afile, "plots")],
                 ["report", tiny, "--design", "start", "--out", os.path.join(afile, "r.html")],
                 ["report", tiny, "--design", "start", "--out", "/proc/self/qftopt.html"]):
        assert main(argv) == 2, argv
        _one_line_error(capsys)
    assert _snapshot(tiny) == before


def test_report_refuses_an_html_named_spec(tmp_path, capsys):
    spec = tmp_path / "spec.html"  # a spec that happens to carry an .html name
    spec.write_text(TINY)
    before = _snapshot(spec)
    assert main(["report", str(spec), "--design", "start", "--out", str(spec)]) == 2
    assert "refusing to overwrite an input file" in _one_line_error(capsys)
    assert _snapshot(spec) == before


def test_simulate_output_paths_checked_before_the_simulation(tmp_path, afile, capsys):
    spec = tmp_path / "paper.yaml"
    shutil.copy(PAPER, spec)
    before = _snapshot(spec)
    for args, needle in ((["--json", str(spec)], "refusing to overwrite an input file"),
                         (["--json", os.path.join(afile, "s.json")], "is a file, not a folder"),
                         (["--plots", afile], "is a file, expected a folder"),
                         (["--plots", str(spec)], "is a file, expected a folder"),
                         (["--json", str(tmp_path)], "is a folder")):
        assert main(["simulate", str(spec), "--design", "hand", *args]) == 2, args
        assert needle in _one_line_error(capsys), args
    assert _snapshot(spec) == before


def test_unwritable_json_from_a_subprocess_is_one_line_exit_2(tmp_path, tiny, afile):
    """The real entry point: no Traceback, one line on stderr, exit 2."""
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", tiny, "--design", "start",
                           "--json", os.path.join(afile, "x", "y.json")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
