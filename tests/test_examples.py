"""The library as a user meets it: the public API, the README's Python
examples run exactly as printed, and the notebooks in examples/ executed
headless in a Jupyter kernel of this interpreter.
"""

import inspect
import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

import saurian_drake

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
EXAMPLES = ROOT / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))


def readme_python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", README.read_text(), flags=re.S | re.M)


def test_every_public_name_says_what_it_returns():
    for name in saurian_drake.__all__:
        obj = getattr(saurian_drake, name)
        doc = inspect.getdoc(obj) or ""
        assert len(doc.split()) >= 8, f"{name}: no docstring to speak of"
        if inspect.isfunction(obj):
            assert re.search(r"\breturns?\b", doc, flags=re.I), f"{name}: says not what it returns"


def test_readme_has_the_two_examples():
    blocks = readme_python_blocks()
    assert len(blocks) == 2
    assert "build_walking_diagram" in blocks[0] and "walk(" in blocks[0]
    assert 'GetInputPort("actuation")' in blocks[1]
    assert 'GetOutputPort("measured_state")' in blocks[1]


def docs_python_blocks() -> list[tuple[str, str]]:
    """(page, code) of every python block of the docs' pages."""
    return [
        (page.name, code)
        for page in sorted(DOCS.glob("*.md"))
        for code in re.findall(r"^```python\n(.*?)^```$", page.read_text(), flags=re.S | re.M)
    ]


def test_the_docs_wire_a_users_system_to_the_walking_diagram():
    (code,) = [code for page, code in docs_python_blocks() if page == "controller.md"]
    # A LeafSystem of the user's own, wired to the walking diagram's exported port.
    assert "(LeafSystem)" in code and "build_walking_diagram" in code
    assert 'robot.GetOutputPort("measured_state")' in code


@pytest.mark.parametrize("index", range(len(docs_python_blocks())))
def test_docs_example_runs_as_printed(index, monkeypatch):
    monkeypatch.chdir(ROOT)
    page, code = docs_python_blocks()[index]
    exec(compile(code, f"docs/{page}, python block", "exec"), {"__name__": "__main__"})


@pytest.mark.parametrize("index", range(len(readme_python_blocks())))
def test_readme_example_runs_as_printed(index, monkeypatch):
    # The examples assert their own physics (a walk at the gait's speed, the
    # feet carrying the robot's weight), so running them is the test.
    monkeypatch.chdir(ROOT)
    code = compile(readme_python_blocks()[index], f"README.md, python block {index + 1}", "exec")
    exec(code, {"__name__": "__main__"})


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


# What each notebook must display: the diagram's picture (SVG), the Meshcat
# recording (HTML) and matplotlib figures (PNG).
SHOWS = {
    "01_walk": {"image/svg+xml", "text/html", "image/png"},
    "02_own_controller": {"image/svg+xml", "text/html", "image/png"},
    "03_gait_design": {"image/png"},
}


def test_there_are_three_notebooks():
    assert [p.stem for p in NOTEBOOKS] == list(SHOWS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path):
    # Each notebook ends with a cell that asserts what it must show; a failing
    # cell raises CellExecutionError. The "python3" kernel is this interpreter.
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(EXAMPLES)}}
    ).execute()
    code_cells = [cell for cell in nb.cells if cell.cell_type == "code"]
    data = [output.get("data", {}) for cell in code_cells for output in cell.outputs]
    assert SHOWS[path.stem] <= {kind for d in data for kind in d}
    if "text/html" in SHOWS[path.stem]:
        # The Meshcat recording, embedded whole, so it plays without a server.
        pages = [d["text/html"] for d in data if "text/html" in d]
        assert any('<iframe srcdoc="' in p and "animation" in p for p in pages)
