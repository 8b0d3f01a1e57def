"""The order the test run hands its items out in (tests/conftest.py): notebooks spread out, files kept whole."""

from __future__ import annotations

from types import SimpleNamespace

from conftest import NOTEBOOK_SPAN, spread_notebooks


def _items(spec):
    return [SimpleNamespace(nodeid=f"{path}::{name}") for path, n in spec for name in range(n)]


def test_notebooks_are_spread_between_whole_files_and_the_run_ends_on_tests():
    tests = _items([(f"tests/test_{c}.py", 3 + i % 4) for i, c in enumerate("abcdefghijklmnopqrst")])
    notebooks = _items([(f"notebooks/{k:02d}.ipynb", 1) for k in range(6)])
    out = spread_notebooks(tests + notebooks)
    assert sorted(it.nodeid for it in out) == sorted(it.nodeid for it in tests + notebooks)   # nothing lost
    files = [it.nodeid.split("::")[0] for it in out]
    runs = [f for i, f in enumerate(files) if i == 0 or f != files[i - 1]]
    assert len(runs) == len(set(runs))                    # every file's items together, in their order
    assert [it.nodeid for it in out if it.nodeid.startswith("tests/")] == [it.nodeid for it in tests]
    where = [i for i, f in enumerate(files) if f.startswith("notebooks/")]
    assert [files[i] for i in where] == [it.nodeid.split("::")[0] for it in notebooks]
    assert where[-1] <= NOTEBOOK_SPAN * len(out) + 6 and where[0] > 0
    gaps = [b - a for a, b in zip(where, where[1:])]
    assert min(gaps) >= 2 and max(gaps) <= 2 * min(gaps) + 6  # evenly, within a file's length


def test_a_run_of_only_notebooks_or_only_tests_keeps_its_order():
    notebooks = _items([(f"notebooks/{k:02d}.ipynb", 1) for k in range(3)])
    tests = _items([("tests/test_a.py", 2), ("tests/test_b.py", 1)])
    assert spread_notebooks(notebooks) == notebooks
    assert spread_notebooks(tests) == tests
