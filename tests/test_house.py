"""The house: vs_lib's layers, read from its own imports.

* The import-linter contracts in ``pyproject.toml`` hold: each layer imports
  only the layers below it, the modules inside each subpackage import each
  other without circles, and the core (everything below ``plots``) never
  imports matplotlib or ipywidgets.
* An import inside a function is allowed only where it saves real import time
  or keeps an optional dependency optional, and it says so on the line above
  (``# lazy: <reason>``).
* Every module docstring points only to files that exist in the repository.
"""

from __future__ import annotations

import ast
import pathlib
import re
import subprocess
import sys

import pytest

importlinter = pytest.importorskip("importlinter")

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "vs_lib"
GENERATED = PKG / "model" / "_generated.py"


def _modules():
    return sorted(p for p in PKG.rglob("*.py") if p != GENERATED)


def test_import_linter_contracts_hold():
    exe = pathlib.Path(sys.executable).with_name("lint-imports")
    out = subprocess.run([str(exe), str(ROOT / "pyproject.toml"), "--no-cache"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert "Contracts:" in out.stdout and " kept" in out.stdout, out.stdout + out.stderr
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def test_every_subpackage_is_a_layer_of_the_contract():
    text = (ROOT / "pyproject.toml").read_text()
    block = text[text.index("[[tool.importlinter.contracts]]"):]
    listed = set(re.findall(r"vs_lib\.(\w+)", block)) | set(re.findall(r'"(\w+)(?: \| \w+)*"', block))
    for sub in sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").exists()):
        assert sub in block, f"vs_lib.{sub} is not placed in a layer of pyproject.toml's contract"
    assert listed


def _function_imports(path: pathlib.Path):
    tree = ast.parse(path.read_text())
    lines = path.read_text().splitlines()
    out = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                above = lines[node.lineno - 2].strip() if node.lineno >= 2 else ""
                out.append((node.lineno, above))
    return out


def test_imports_inside_functions_say_why():
    unexplained = []
    for path in _modules():
        for lineno, above in _function_imports(path):
            if not re.match(r"# lazy: \S.{8,}", above):
                unexplained.append(f"{path.relative_to(ROOT)}:{lineno}")
    assert not unexplained, ("imports inside functions without a '# lazy: <reason>' line above them: "
                             + ", ".join(unexplained))


def test_module_docstrings_point_only_into_the_repository():
    bad = []
    for path in _modules():
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        if "DESIGN.md" in doc or "shared/" in doc or "../" in doc:
            bad.append(f"{path.relative_to(ROOT)}: points outside the repository")
        for ref in re.findall(r"\bvs_lib/[\w/]+\.py\b", doc):
            if not (ROOT / ref).exists():
                bad.append(f"{path.relative_to(ROOT)}: {ref} does not exist")
        for ref in re.findall(r"\b(?:tests|benchmarks|notebooks)/[\w.-]+\.(?:py|ipynb)\b", doc):
            if not (ROOT / ref).exists():
                bad.append(f"{path.relative_to(ROOT)}: {ref} does not exist")
    assert not bad, bad


def test_no_module_over_600_lines_except_the_generated_one():
    big = {str(p.relative_to(ROOT)): n for p in _modules() if (n := len(p.read_text().splitlines())) > 600}
    assert not big, big


#: Import name -> distribution name, where they differ or the package is not in the standard library.
_DISTRIBUTIONS = {"numpy": "numpy", "scipy": "scipy", "sympy": "sympy", "casadi": "casadi", "control": "control",
                  "matplotlib": "matplotlib", "ipywidgets": "ipywidgets", "joblib": "joblib", "rotorpy": "rotorpy",
                  "distributed": "distributed", "dask": "dask"}


def _declared():
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    name = lambda req: re.split(r"[<>=!~ \[]", req, maxsplit=1)[0].lower()  # noqa: E731
    extras = {k: {name(r) for r in v} for k, v in project.get("optional-dependencies", {}).items()}
    return {name(r) for r in project["dependencies"]}, extras


def test_every_module_level_import_is_a_declared_dependency():
    """`pip install .` must import every module; an extra's module may import that extra's packages."""
    core, extras = _declared()
    optional = set().union(*extras.values())
    missing = []
    for path in _modules():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                tops = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops = [node.module.split(".")[0]]
            else:
                continue
            for top in tops:
                if top in sys.stdlib_module_names or top in ("vs_lib", "__future__"):
                    continue
                dist = _DISTRIBUTIONS.get(top)
                assert dist is not None, f"{path.relative_to(ROOT)} imports {top}: add it to _DISTRIBUTIONS"
                if dist not in core and dist not in optional:
                    missing.append(f"{path.relative_to(ROOT)} imports {top} ({dist}), declared nowhere")
                elif dist not in core:
                    # an optional package: only a module that nothing of the core imports may use it
                    importers = [p for p in _modules() if re.search(
                        rf"^\s*(from|import) vs_lib\.{'.'.join(path.relative_to(PKG).with_suffix('').parts)}\b",
                        p.read_text(), re.M)]
                    if importers:
                        missing.append(f"{path.relative_to(ROOT)} needs the extra with {dist} but is imported by "
                                       f"{[str(p.relative_to(ROOT)) for p in importers]}")
    assert not missing, missing


def test_the_layer_contract_catches_an_import_that_runs_back_up(tmp_path):
    """The check can fail: a copy of the package with model importing sim breaks the layers contract."""
    import shutil
    shutil.copytree(PKG, tmp_path / "vs_lib", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    state = tmp_path / "vs_lib" / "model" / "state.py"
    state.write_text(state.read_text() + "\nfrom vs_lib.sim import runner  # an arrow back up\n")
    exe = pathlib.Path(sys.executable).with_name("lint-imports")
    out = subprocess.run([str(exe), "pyproject.toml", "--no-cache"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert out.returncode != 0, out.stdout[-3000:]
    assert "BROKEN" in out.stdout and "vs_lib.model.state" in out.stdout, out.stdout[-3000:]


def test_no_module_imports_its_own_package():
    """A module never reaches its siblings through its own package's __init__ (a circle import-linter's
    sibling contract does not see); it imports the sibling module itself."""
    offenders = []
    for path in _modules():
        rel = path.relative_to(PKG)
        if len(rel.parts) < 2 or rel.name == "__init__.py":
            continue
        pkg = rel.parts[0]
        siblings = {p.stem for p in (PKG / pkg).glob("*.py")}
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (
                    (node.module == "vs_lib" and any(a.name == pkg for a in node.names))
                    or (node.module == f"vs_lib.{pkg}" and any(a.name not in siblings for a in node.names))):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, offenders
