"""The study notebooks in ``notebooks/``: committed clean, and each one runs top to bottom.

Policy (enforced here): notebooks are committed **without outputs** — every code cell has
``outputs == []`` and ``execution_count is None`` — so diffs show code and prose only and no
stale numbers are kept in the repository. Clear them before committing, e.g.
``jupyter nbconvert --clear-output --inplace notebooks/*.ipynb``.

The execution tests (marker ``notebooks``, part of ``make test``) run every notebook with a
real kernel through nbclient, with the working directory ``notebooks/``,
``SMCDESIGN_NOTEBOOK_QUICK=1`` (short horizons, few Monte Carlo samples) and
``MPLBACKEND=Agg``. Any cell that raises fails the test with the cell's traceback.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
EXPECTED = (
    "01_friction_identification.ipynb",
    "02_surface_design.ipynb",
    "03_paper_reproduction.ipynb",
    "04_robustness_study.ipynb",
)
#: Per-cell timeout [s] in quick mode (the slowest cell takes a few seconds on 2 cores).
CELL_TIMEOUT = 300
QUICK_ENV = "SMCDESIGN_NOTEBOOK_QUICK"


def _ids(paths: list[Path]) -> list[str]:
    return [p.stem for p in paths]


def _read(path: Path):  # type: ignore[no-untyped-def]
    return nbformat.read(str(path), as_version=4)


def _source(nb) -> str:  # type: ignore[no-untyped-def]
    return "\n".join(c.source for c in nb.cells)


def test_all_study_notebooks_present() -> None:
    names = {p.name for p in NOTEBOOKS}
    missing = [n for n in EXPECTED if n not in names]
    assert not missing, f"missing notebooks in {NB_DIR}: {missing}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_committed_without_outputs(path: Path) -> None:
    nb = _read(path)
    nbformat.validate(nb)
    dirty = [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)
    ]
    assert not dirty, (
        f"{path.name}: code cells {dirty} have outputs or an execution count; clear them "
        "before committing (jupyter nbconvert --clear-output --inplace notebooks/*.ipynb)"
    )
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3", (
        f"{path.name}: kernelspec must be the generic 'python3' (no machine-specific kernels)"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_is_self_contained(path: Path) -> None:
    """Reads the quick-mode switch and no absolute paths outside the package."""
    src = _source(_read(path))
    assert QUICK_ENV in src, f"{path.name} does not read ${QUICK_ENV}"
    for bad in ("/work/", "/home/"):
        assert bad not in src, f"{path.name} refers to the absolute path {bad!r}"


@pytest.fixture()
def venv_kernel(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A private 'python3' kernelspec for this interpreter (nothing registered globally).

    JUPYTER_PATH is searched first, so a user-level 'python3' spec pointing at another
    interpreter cannot be picked up instead of the one running the tests.
    """
    spec = tmp_path / "jupyter" / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (test)",
        "language": "python",
    }))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv(QUICK_ENV, "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return "python3"


@pytest.mark.notebooks
@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_executes(path: Path, venv_kernel: str) -> None:
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = _read(path)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name=venv_kernel,
        allow_errors=False,
        resources={"metadata": {"path": str(NB_DIR)}},
    )
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name}: a cell failed:\n{exc}", pytrace=False)
    elapsed = time.perf_counter() - t0
    n_code = sum(c.cell_type == "code" for c in nb.cells)
    assert all(
        c.execution_count is not None for c in nb.cells if c.cell_type == "code"
    ), f"{path.name}: not every code cell ran"
    print(f"{path.name}: {n_code} code cells in {elapsed:.1f} s (quick mode)")
