"""Every script in examples/ runs to completion (as CI runs it)."""

import glob
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "examples", "*.py")))
SLOW = {"engineer_specs.py"}  # solves a margins and a step spec, and bisects with python-control


def test_there_are_examples():
    assert EXAMPLES


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if os.path.basename(p) in SLOW else p
                                  for p in EXAMPLES], ids=os.path.basename)
def test_example_runs(path):
    proc = subprocess.run([sys.executable, path], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip()
    if os.path.basename(path) == "custom_problem.py":
        # the optimum is verified, the hand design (hf gain 40) is not; the margins agree with python-control
        # the verdict names its level: verified on sampled members, not certified
        assert "optimum (verified on" in proc.stdout and "sampled members by the checker; not certified)" in proc.stdout
        assert "over the dense range with closed-loop stability (sampled, not certified)" in proc.stdout
        line = next(l for l in proc.stdout.splitlines() if "python-control phase margin" in l)
        pc = float(line.split("python-control phase margin ")[1].split()[0])
        ours = float(line.split("(qftopt: ")[1].split()[0])
        assert abs(pc - ours) < 0.01
    if os.path.basename(path) == "engineer_specs.py":
        # margins and step specs: verified; the worst overshoot is python-control's; the optimum
        # agrees with an independent bisection (python-control step responses) within 1 %
        assert "optimum (verified on" in proc.stdout
        line = next(l for l in proc.stdout.splitlines() if l.startswith("worst member's overshoot"))
        ours = float(line.split("qftopt ")[1].split()[0])
        pc = float(line.split("python-control ")[1].split()[0])
        assert abs(ours - pc) < 1e-2  # percent: 1e-4 of the final value
        line = next(l for l in proc.stdout.splitlines() if l.startswith("independent bisection"))
        assert float(line.split("relative difference ")[1].rstrip(")")) < 0.01
