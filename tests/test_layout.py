"""The package's stages import only the stages before them (the pipeline of ``qftopt/__init__``).

Read from the source (every ``import``, those inside functions included), so a lazy import
that would turn the pipeline around is caught as surely as a top-level one.
"""

import ast
import pathlib
import subprocess
import sys

import qftopt

PACKAGE = pathlib.Path(qftopt.__file__).parent

# stage → the stages it may import (besides itself)
BASE = {"errors", "common"}
ALLOWED = {
    "errors": set(),
    "common": {"errors"},
    "expressions": BASE,
    "kinds": BASE | {"expressions"},
    "spec": BASE | {"expressions", "kinds"},
    "evaluate": BASE | {"expressions", "kinds", "spec"},
    "verify": BASE | {"expressions", "kinds", "spec", "evaluate"},
    "certify": BASE | {"expressions", "kinds", "spec", "evaluate", "verify"},
    # certified synthesis (qftopt/synthesis/certified.py) asks the certifier, as the rounds ask the checker
    "synthesis": BASE | {"expressions", "kinds", "spec", "evaluate", "verify", "certify"},
    "views": BASE | {"expressions", "kinds", "spec", "evaluate", "verify"},
    # the hook to nonlinear models; the report and the CLI reach a model only through it
    "validation": BASE,
    "servo": BASE | {"expressions", "kinds", "spec", "evaluate", "verify", "views", "validation"},
    "report": BASE | {"expressions", "kinds", "spec", "evaluate", "verify", "views", "validation"},
    "cli": BASE | {"expressions", "kinds", "spec", "evaluate", "verify", "certify", "synthesis", "views",
                   "validation", "report", "api"},
}


def _stage(module: str) -> str:
    """``qftopt.verify.check`` → ``verify``; ``qftopt`` itself is the public API."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "api"


def _imports(path: pathlib.Path):
    """Absolute names of the qftopt modules (and third-party roots) a file imports."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import (the package imports absolutely)"
            if node.module == "qftopt":
                # ``from qftopt import stage`` names a stage; anything else is the public API
                for alias in node.names:
                    yield f"qftopt.{alias.name}" if alias.name in ALLOWED else "qftopt"
            else:
                yield node.module


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if rel.parts == ("__init__",):
            continue  # the public API may reach every stage
        yield path, rel.parts[0]


def test_every_module_belongs_to_a_known_stage():
    assert {stage for _, stage in _modules()} == set(ALLOWED)


def test_stages_import_only_earlier_stages():
    wrong = []
    for path, stage in _modules():
        for name in _imports(path):
            if name.split(".")[0] != "qftopt":
                continue
            target = _stage(name)
            if target != stage and target not in ALLOWED[stage]:
                wrong.append(f"{path.relative_to(PACKAGE)} imports {name}")
    assert wrong == []


def test_the_checker_imports_no_casadi_and_nothing_of_what_it_judges():
    for path, stage in _modules():
        if stage in ("verify", "evaluate", "spec", "expressions", "common", "certify"):
            roots = {name.split(".")[0] for name in _imports(path)}
            assert "casadi" not in roots, path
    code = ("import sys, qftopt, qftopt.verify.check, qftopt.verify.margins, qftopt.verify.stability\n"
            "print(sorted(m for m in sys.modules if m == 'casadi' or m.startswith(('qftopt.synthesis', "
            "'qftopt.views'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_rules_catch_a_reversed_import(tmp_path):
    """The walk sees imports inside functions: a checker that imported the optimizer fails."""
    bad = tmp_path / "check.py"
    bad.write_text("def f():\n    from qftopt.synthesis.rounds import solve\n")
    names = list(_imports(bad))
    assert names == ["qftopt.synthesis.rounds"]
    assert _stage(names[0]) not in ALLOWED["verify"]
