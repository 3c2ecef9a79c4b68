"""Layout rules of the Python package (docs/architecture.md, "Python package")."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from qcdos import design

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "qcdos"


OLD_PUBLIC_NAMES = ["DosConstants", "TransientConstant", "DesignReport", "analyze", "transient_constant",
                    "spectral_radius", "consensus_gain", "observer_gain", "scalar_gamma2", "scalar_dos_bound",
                    "max_consecutive_losses", "laplacian_eigenvalues", "laplacian_extremes", "DENSE_EIGEN_LIMIT"]


def test_design_package_reexports_every_public_name():
    for name in OLD_PUBLIC_NAMES:
        assert hasattr(design, name), name
    assert set(design.__all__) <= set(dir(design))
    assert callable(design.analyze) and design.analyze.__module__ == "qcdos.design.analysis"


def _imports_of_private_names(path: Path):
    """(line, module, name) of every `from .x import _name` of a qcdos module (the extension _core aside)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            for alias in node.names:
                dunder = alias.name.startswith("__") and alias.name.endswith("__")  # __version__
                if alias.name.startswith("_") and not dunder and alias.name != "_core" and node.module != "_core":
                    yield node.lineno, node.module, alias.name


def test_no_module_imports_another_modules_private_names():
    offenders = [(str(p.relative_to(PACKAGE)), *hit) for p in sorted(PACKAGE.rglob("*.py"))
                 for hit in _imports_of_private_names(p)]
    assert offenders == []


def test_importing_design_does_not_import_scipy_signal():
    code = "import sys, qcdos.design; print('scipy.signal' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _imported_modules(path: Path) -> set[str]:
    """Every qcdos module a file imports (top level or inside functions), as dotted names under qcdos."""
    rel = path.relative_to(PACKAGE).with_suffix("")
    package = list(rel.parts[:-1])  # the package a relative import starts from (also for __init__.py)
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
            if node.module:
                found.add(".".join(base + node.module.split(".")))
            else:
                found.update(".".join(base + [a.name]) for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name.removeprefix("qcdos.") for a in node.names if a.name.startswith("qcdos"))
    return found


def test_reference_model_and_design_never_use_the_compiled_module():
    for path in [PACKAGE / "reference.py", PACKAGE / "reference_unquantized.py", *sorted((PACKAGE / "design").glob("*.py"))]:
        used = _imported_modules(path)
        assert "_core" not in used, path.name
        if path.parent.name == "design":
            assert not used & {"simulate", "reference", "batch", "agent"}, (path.name, used)


def test_the_import_scanner_sees_lazy_imports():
    # simulate.py imports _core inside a function: the rule above would catch the same in reference.py
    assert "_core" in _imported_modules(PACKAGE / "simulate.py")
    assert "design.steps" in _imported_modules(PACKAGE / "design" / "theorem1.py")


def test_design_modules_import_scipy_only_inside_functions():
    # `import qcdos` imports qcdos.design; SciPy's submodules cost more than NumPy itself to import.
    for path in sorted((PACKAGE / "design").glob("*.py")):
        top = [n for n in ast.parse(path.read_text()).body if isinstance(n, (ast.Import, ast.ImportFrom))]
        names = [a.name for n in top if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in top if isinstance(n, ast.ImportFrom) and n.level == 0]
        assert not [m for m in names if m.split(".")[0] == "scipy"], (path.name, names)


#: The order of docs/architecture.md ("Parts and what each may import"), bottom up.
LAYERS = ["errors", "limits", "_util", "_core", "agent", "dos_schedule", "dos_generators", "dos", "dos_families",
          "scenario", "trace", "_summaries", "loss_models", "loss", "reference_common", "reference",
          "reference_unquantized", "simulate", "_batch_args", "batch", "design", "examples",
          "config", "report_render", "report", "paper", "plot", "study", "adversary", "cli", "__main__",
          "__init__"]


def _top_level_imports(path: Path) -> set[str]:
    """The qcdos modules a file imports at module level (not inside functions), by top-level name."""
    rel = path.relative_to(PACKAGE).with_suffix("")
    package = list(rel.parts[:-1])
    found = set()
    for node in ast.parse(path.read_text(), filename=str(path)).body:
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
            targets = [base + node.module.split(".")] if node.module else [base + [a.name] for a in node.names]
            found.update(t[0] for t in targets if t)
    return found


def test_module_level_imports_only_go_down_the_layers():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        me = rel.parts[0] if rel.parts[0] != "__init__" else "__init__"
        if me not in LAYERS:
            raise AssertionError(f"{rel}: not placed in docs/architecture.md's table")
        for other in _top_level_imports(path):
            if other == me:
                continue  # inside the design package
            assert LAYERS.index(other) < LAYERS.index(me), f"{rel} imports {other} at module level"
