"""The notebooks run top to bottom on a fresh kernel."""

from __future__ import annotations

import time

import nbformat
from nbclient import NotebookClient


def test_stiffness_curves_notebook_runs(root):
    path = root / "notebooks" / "stiffness_curves.ipynb"
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    elapsed = time.perf_counter() - t0
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "predicted tip stiffness" in text and "fitted" in text
    assert any(o.output_type == "display_data" and "image/png" in o.get("data", {})
               for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    print(f"notebook ran in {elapsed:.1f} s")
