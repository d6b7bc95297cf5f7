"""``examples/paper.ipynb`` runs as shipped, in a real Jupyter kernel, and prints true numbers."""

import re

import pytest
from conftest import ROOT

from quad_ctrl import load_scenario, run

pytestmark = pytest.mark.slow  # a kernel, a sweep and a report: about a minute


def test_the_paper_notebook_executes_and_its_numbers_are_the_runs(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "examples" / "paper.ipynb", as_version=4)
    NotebookClient(nb, timeout=1800, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()  # fmt: skip
    text = "\n".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    sc = load_scenario("paper")
    for label in ("hinf", "composite"):
        iae = run(sc, label).metrics.iae
        assert re.search(rf"{label}\s+completed\s+IAE {iae:.4f} rad s", text), (label, text)
        assert re.search(rf"{label}\s+IAE {iae:.4f}, roll phase margin", text)
    assert "success" in text and "95 % CI" in text
    assert re.search(r"roll: gain margin 14\.6\d dB", text)  # 2 J / (a T) = 14.68 dB
    assert (tmp_path / "runs" / "notebook" / "report" / "report.html").is_file()
