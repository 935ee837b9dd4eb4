"""The notebooks of notebooks/ run headless against a small synthetic store (written once
per session by sedtrans.synthetic with the package's own writers), and are committed
without outputs."""
from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from sedtrans import synthetic

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
#: One per figure group of the paper (Figs. 1, 2, 3-4, 5, ..., 14).
GROUPS = ("fig01", "fig02", "fig03_04", "fig05", "fig06", "fig07", "fig08", "fig09", "fig10", "fig11", "fig12",
          "fig13", "fig14")


@pytest.fixture(scope="session")
def store(tmp_path_factory):
    return synthetic.write_store(tmp_path_factory.mktemp("store"))


#: and the notebooks of measurements beyond the paper (named beyond_*), read from committed tables
BEYOND = ("beyond_tsat_suspension_threshold.ipynb",)


def test_there_is_a_notebook_per_figure_group():
    figures = [n.name for n in NOTEBOOKS if not n.name.startswith("beyond_")]
    assert [next((n for n in figures if n.startswith(g + "_")), None) for g in GROUPS] == figures
    assert [n.name for n in NOTEBOOKS if n.name.startswith("beyond_")] == list(BEYOND)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_headless_on_a_store(path, store, monkeypatch):
    """Executes every cell (an error in any fails the test) and draws at least one figure."""
    monkeypatch.setenv("SEDTRANS_STORE", str(store))
    monkeypatch.delenv("MPLBACKEND", raising=False)       # the kernel's inline backend: figures as PNG outputs
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    texts = [o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert any(texts), "the notebook prints its numbers"
    assert "Traceback" not in "".join(texts)
    assert any("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.outputs)
