"""Fixtures shared by the vision tests: the default track and the simulation camera.

Under pytest-xdist (CI: ``-n 2`` on 2 cores) the workers share the cores. NumPy's OpenBLAS would
start one thread per core in every worker, and in every notebook kernel, joblib worker and
subprocess a worker starts (they inherit this environment): more BLAS threads than cores, which
spin and wait for each other and slow the small matrix products of many tests several-fold.
One BLAS thread per worker, set here before NumPy is first imported in the worker; a run
that sets the variable itself keeps its own value.
"""

from __future__ import annotations

import importlib.util
import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import browser_helpers  # noqa: E402 - the browser test's own paths (tests/browser_helpers.py)
import pytest  # noqa: E402

from vs_lib.model.camera import Camera  # noqa: E402
from vs_lib.world.pipeline import Pipeline  # noqa: E402


@pytest.fixture(scope="module")
def track():
    return Pipeline.paper_sim_track()


@pytest.fixture(scope="module")
def cam():
    return Camera.paper_sim()


#: Notebooks that another test executes whole, cell by cell, failing on any error, as nbmake
#: does: tests/test_browser.py runs notebook 12 in JupyterLab, tests/test_book.py builds the
#: book of 00 and 01. When that test is collected and can run here, nbmake does not run the
#: same notebook a second time (a `pytest notebooks` run without those tests keeps them all).
RUN_WHOLE_BY = {
    "tests/test_browser.py": ("12_design_studio.ipynb",),
    "tests/test_book.py": ("00_start_here.ipynb", "01_camera_and_line_feature.ipynb"),
}


def _can_run(test_file: str) -> bool:
    """Whether ``test_file`` runs here rather than skips (what it needs is installed)."""
    if test_file == "tests/test_browser.py":
        return browser_helpers.CHROMIUM.exists() and importlib.util.find_spec("playwright") is not None
    return all(importlib.util.find_spec(m) is not None for m in ("nbclient", "nbconvert", "pdoc"))


#: Share of the test files' run over which the notebooks are spread (:func:`spread_notebooks`).
NOTEBOOK_SPAN = 0.75


def spread_notebooks(items: list) -> list:
    """The items with the notebooks spread evenly over the first :data:`NOTEBOOK_SPAN` of the test files' items.

    A notebook is among the longest items (30-100 s in CI). Collected last, as `tests notebooks` collects
    them, they are what pytest-xdist's workers hand out at the end, so the run ends with one worker
    finishing a notebook while the other has nothing left. Spread out, the run ends on short tests.
    A notebook goes in only between two test files, never inside one, so that a module's fixtures are
    set up once; the order is the same in every worker, as the scheduler needs.
    """
    notebooks = [it for it in items if it.nodeid.startswith("notebooks/")]
    rest = [it for it in items if not it.nodeid.startswith("notebooks/")]
    if not notebooks or not rest:
        return items
    files = [it.nodeid.split("::")[0] for it in rest]
    starts = [i for i in range(len(rest)) if i == 0 or files[i] != files[i - 1]]       # where a test file begins
    out, done = [], 0
    for k, nb in enumerate(notebooks):
        want = (k + 0.5) * NOTEBOOK_SPAN * len(rest) / len(notebooks)
        cut = max(done, min(starts, key=lambda s: abs(s - want)))    # the file boundary nearest to where it is due
        out.extend(rest[done:cut])
        out.append(nb)
        done = cut
    out.extend(rest[done:])
    return out


def pytest_collection_modifyitems(config, items):
    """Deselect nbmake's run of a notebook of :data:`RUN_WHOLE_BY` when its test runs it; spread the notebooks out.

    See :func:`spread_notebooks` for the order.
    """
    files = {item.nodeid.split("::")[0] for item in items}
    done_elsewhere = {nb for test, nbs in RUN_WHOLE_BY.items() if test in files and _can_run(test) for nb in nbs}
    twice = [item for item in items if item.nodeid.split("::")[0].startswith("notebooks/")
             and item.nodeid.split("::")[0][len("notebooks/"):] in done_elsewhere]
    if twice:
        config.hook.pytest_deselected(items=twice)
        items[:] = [item for item in items if item not in twice]
    items[:] = spread_notebooks(items)
