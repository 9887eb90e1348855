"""The documentation stays true: the README's Python example runs and gives finite stresses at its final
strain; every relative link in README.md and docs/*.md points to an existing file; the API reference
(pdoc) builds from the docstrings of every module of isofin_fx."""
import math
import re
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
MARKDOWN = [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))
# Pages written on other branches; they are merged into main before CI.  Where one is not there yet, only
# the links to it are skipped (named in the skip reason), every other link is still checked.
OTHERS = {"docs/solver.md", "docs/paraview.md", "docs/install.md", "docs/beams.md", "docs/networks.md",
          "docs/fig9.md"}
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def readme_example():
    """The first ```python block of README.md."""
    blocks = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), flags=re.S)
    assert blocks, "README.md has no ```python block"
    return blocks[0]


def _links():
    out = []
    for md in MARKDOWN:
        text = re.sub(r"```.*?```", "", md.read_text(), flags=re.S)  # links inside code blocks are code
        for target in LINK.findall(text):
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # web addresses, mailto:, anchors within the page
            out.append((md.relative_to(REPO).as_posix(), target.split("#")[0]))
    return out


def test_readme_example_runs_and_gives_finite_stress(tmp_path, monkeypatch):
    code = readme_example()
    assert len(code.strip().splitlines()) <= 25, "the README promises about 20 lines"
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__main__"}
    exec(compile(code, "README.md example", "exec"), namespace)
    run = namespace["run"]
    assert run.error is None
    strain = run.column("strain")
    assert strain[-1] == pytest.approx(0.1, rel=1e-12)
    for col in ("sigma_x1_x_over_E", "sigma_y1_y_over_E"):
        s = run.column(col)[-1]
        assert math.isfinite(s) and s > 0, (col, s)
    assert np.all(np.isfinite(run.column("frac_membrane")[1:]))
    for name in ("biaxial.csv", "biaxial.xdmf", "biaxial_summary.json", "stress_strain.png"):
        assert (tmp_path / "out" / "example" / name).is_file(), name
    run.problem.close()


def test_markdown_has_links():
    assert len(_links()) >= 10


@pytest.mark.parametrize("page,target", _links(), ids=lambda v: str(v))
def test_relative_link_resolves(page, target):
    path = (REPO / page).parent / target
    rel = path.resolve().relative_to(REPO).as_posix() if path.resolve().is_relative_to(REPO) else str(path)
    if not path.exists() and rel in OTHERS:
        pytest.skip(f"{rel} (linked from {page}) is written on another branch and not merged here yet")
    assert path.exists(), f"{page}: broken link {target!r} (no {rel})"


def test_figures_name_their_script():
    """Every picture the docs show is made by a script the docs name next to it (within a paragraph)."""
    for md in MARKDOWN:
        text = md.read_text()
        for img in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", text):
            if img.startswith("http"):
                continue
            i = text.index(img)
            near = text[max(0, i - 400):i + 600]
            assert re.search(r"`[\w/]+\.py`", near), f"{md.name}: no script named next to {img}"


def test_api_reference_builds(tmp_path):
    pdoc = pytest.importorskip("pdoc", reason="pdoc is not installed (pip install -e '.[docs]', or make docs)")
    import warnings

    import pdoc.render

    pdoc.render.configure(docformat="numpy")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc("isofin_fx", output_directory=tmp_path)
    problems = [str(w.message) for w in caught if "pdoc" in (w.filename or "") or "import" in str(w.message)]
    assert not problems, problems
    modules = sorted(p.stem for p in (REPO / "isofin_fx").glob("*.py") if p.stem != "__init__")
    for m in modules:
        page = tmp_path / "isofin_fx" / f"{m}.html"
        assert page.is_file() and page.stat().st_size > 1000, m
    assert (tmp_path / "index.html").is_file()
