"""Every relative link in the README, the notebooks and the solutions' README points at a file or
folder of the repository, and every notebook links to its neighbours in the reading order."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: Markdown links and images, ``[text](target)`` or ``![alt](target)``; HTML ``src=``/``href=``.
LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|(?:src|href)=\"([^\"]+)\"")


def relative_links(text: str) -> list[str]:
    """The link targets of ``text`` that are paths in the repository (no scheme, no anchor-only
    link), without their ``#anchor``."""
    out = []
    for m in LINK.finditer(text):
        target = m.group(1) or m.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        out.append(target.split("#", 1)[0])
    return out


def markdown_of(path: Path) -> str:
    if path.suffix == ".ipynb":
        nb = nbformat.read(path, as_version=4)
        return "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    return path.read_text()


DOCUMENTS = [ROOT / "README.md", *NOTEBOOKS, *sorted(ROOT.glob("solutions/*.md"))]


def test_the_link_finder_on_a_hand_made_text():
    text = (
        "[a](01_x.ipynb) ![b](../data/f.png) [web](https://example.org/x) [anchor](#top) "
        '[c](dir/file.md#part) <img src="img/p.png"> [d](e.md "title")'
    )
    assert relative_links(text) == [
        "01_x.ipynb",
        "../data/f.png",
        "dir/file.md",
        "img/p.png",
        "e.md",
    ]


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(path):
    missing = [t for t in relative_links(markdown_of(path)) if not (path.parent / t).exists()]
    assert not missing, f"{path.relative_to(ROOT)} links to missing files: {missing}"


@pytest.mark.parametrize("k", range(len(NOTEBOOKS)), ids=lambda k: NOTEBOOKS[k].stem)
def test_every_notebook_links_to_its_neighbours(k):
    targets = set(relative_links(markdown_of(NOTEBOOKS[k])))
    wanted = {NOTEBOOKS[j].name for j in (k - 1, k + 1) if 0 <= j < len(NOTEBOOKS)}
    assert wanted <= targets, f"{NOTEBOOKS[k].name} does not link to {sorted(wanted - targets)}"
