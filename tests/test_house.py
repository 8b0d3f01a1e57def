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
