"""The views' speed-ups keep their results: every figure drawn once (the report embeds the very
PNG bytes of the files), and the analyses, figures and nonlinear simulations in forked worker
processes (:func:`qftopt.common.workers.fork_map`) give what the serial path gives, bit for bit.
"""

import base64
import os
import re

import numpy as np
import pytest

import qftopt
from qftopt import report as rp
from qftopt.common import workers as pool
from qftopt.servo import simulation as sm
from qftopt.cli import main

from test_files import TINY

FORK = pool.default_workers(2) >= 2
needs_fork = pytest.mark.skipif(not FORK, reason="no fork here: everything runs serially")


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return str(path)


def _same(a, b, where="") -> None:
    """Equal, with arrays and floats compared bit for bit (nan equal to nan)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), where
    elif isinstance(a, float):
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _drop_seconds(x):
    if isinstance(x, dict):
        return {k: _drop_seconds(v) for k, v in x.items() if k != "seconds"}
    if isinstance(x, list):
        return [_drop_seconds(v) for v in x]
    return x


# --------------------------------------------------------------------------- fork_map


def test_fork_map_gives_the_serial_results_in_order():
    items = list(range(9))
    offset = 10  # a closure: inherited at the fork, never pickled
    assert pool.fork_map(lambda x: x * x + offset, items, workers=2) == [x * x + offset for x in items]
    assert pool.fork_map(lambda x: x, [], workers=2) == []
    seen = []
    pool.fork_map(lambda x: x, items, workers=2, each=seen.append)
    assert seen == items


@needs_fork
def test_fork_map_runs_in_other_processes_and_not_nested():
    pids = pool.fork_map(lambda x: os.getpid(), range(4), workers=2)
    assert os.getpid() not in pids
    inner = pool.fork_map(lambda x: len(set(pool.fork_map(lambda y: os.getpid(), range(3), workers=2))), range(2),
                          workers=2)
    assert inner == [1, 1]  # inside a worker: serial


def test_fork_map_serial_with_one_worker(monkeypatch):
    pid = os.getpid()
    assert pool.fork_map(lambda x: os.getpid(), range(3), workers=1) == [pid] * 3
    monkeypatch.setenv("QFTOPT_WORKERS", "1")
    assert pool.default_workers() == 1
    assert pool.fork_map(lambda x: os.getpid(), range(3)) == [pid] * 3


def test_fork_map_raises_the_error_of_a_failing_item_as_the_serial_loop():
    def f(x):
        if x == 3:
            raise ValueError("item 3")
        return x

    with pytest.raises(ValueError, match="item 3"):
        pool.fork_map(f, range(6), workers=2)


# --------------------------------------------------------------------------- same results


@needs_fork
def test_parallel_simulations_equal_serial_bit_for_bit(raw):
    raw["simulation"]["prefilter"] = "reference"  # no fit: the runs alone
    spec = qftopt.load_spec(raw)
    designs = {n: spec.reference_designs[n] for n in ("hand", "pi_only")}
    serial = {n: sm.simulate_design(spec, d, n, "small_step", quiet=True) for n, d in designs.items()}
    parallel = sm.simulate_designs(spec, designs, scenario="small_step", workers=2)
    _same(_drop_seconds(serial), _drop_seconds(parallel))
    assert all(r["seconds"] > 0 for r in parallel.values())


@pytest.mark.slow
@needs_fork
def test_prefilter_fit_in_a_worker_equals_the_serial_fit(paper_spec):
    """The fit is sensitive to the BLAS kernels' rounding (one thread instead of two moved the
    fitted F of hand_iteration1 from gain 48.45 to 964.5): workers fit as the parent does."""
    d = paper_spec.reference_designs["hand_iteration1"]
    serial = rp.analyze(paper_spec, d, bounds=False)["prefilter"]
    par = rp.analyze_all(paper_spec, {"a": d, "b": d}, bounds=False, workers=2, quiet=True)
    for a in par.values():
        assert a["prefilter"].num == serial.num and a["prefilter"].den == serial.den


@needs_fork
def test_parallel_analyses_equal_serial(tiny):
    spec = qftopt.load_spec(tiny)
    designs = {"start": spec.reference_designs["start"], "other": {"Kp": 8.0, "Ki": 3.0}}
    serial = rp.analyze_all(spec, designs, workers=1, quiet=True)
    parallel = rp.analyze_all(spec, designs, workers=2, quiet=True)
    for n in designs:
        _same(serial[n]["time"], parallel[n]["time"], n)
        _same(serial[n]["loop_margins"], parallel[n]["loop_margins"], n)
        for x, y in zip(serial[n]["bounds"].intersection, parallel[n]["bounds"].intersection):
            _same(x.distance_db(np.linspace(-30, 30, 61)), y.distance_db(np.linspace(-30, 30, 61)), n)
        _same(_drop_seconds(serial[n]["check"].to_dict()), _drop_seconds(parallel[n]["check"].to_dict()), n)


# --------------------------------------------------------------------------- figures drawn once


def test_report_embeds_the_png_files_written(tmp_path, tiny, capsys):
    plots, page = tmp_path / "plots", tmp_path / "r.html"
    assert main(["solve", tiny, "--quiet", "--plots", str(plots), "--report", str(page)]) in (0, 1)
    html = page.read_text()
    embedded = [base64.b64decode(x) for x in re.findall(r'src="data:image/png;base64,([^"]+)"', html)]
    stems = ["nichols_optimum", "families_optimum", "nichols_start", "families_start", "steps"]
    assert embedded == [(plots / f"{s}.png").read_bytes() for s in stems]
    assert sorted(os.listdir(plots)) == sorted(f"{s}.{e}" for s in stems for e in ("png", "svg"))
    svg = (plots / "steps.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg


def test_report_the_same_serial_and_parallel(tmp_path, tiny, monkeypatch, capsys):
    assert main(["report", tiny, "--design", "start", "--out", str(tmp_path / "p.html")]) in (0, 1)
    monkeypatch.setenv("QFTOPT_WORKERS", "1")
    assert main(["report", tiny, "--design", "start", "--out", str(tmp_path / "s.html")]) in (0, 1)
    assert (tmp_path / "p.html").read_bytes() == (tmp_path / "s.html").read_bytes()


def test_figures_have_no_layout_engine_and_fill_their_canvas(tiny):
    """Fixed margins (no tight_layout / bbox "tight" passes): the PNG is the figure's size."""
    from PIL import Image
    import io

    spec = qftopt.load_spec(tiny)
    a = rp.analyze_all(spec, {"start": spec.reference_designs["start"]}, quiet=True)
    for stem, make in rp.figure_makers(spec, a).items():
        fig = make()
        assert fig.get_layout_engine() is None, stem
        w, h = fig.get_size_inches()
        png = rp.plot.render(fig, ("png",))["png"]
        assert Image.open(io.BytesIO(png)).size == (round(w * rp.plot.FILE_DPI), round(h * rp.plot.FILE_DPI))
