"""The site builder's steps that need no Sphinx: static pages from executed notebooks, the landing
page, the source links. The built site itself is checked in a browser by ``test_site.py``."""

from __future__ import annotations

import nbformat
import pytest

from cso_tutorial.commands import book
from cso_tutorial.commands.book_sphinx import markdown_docstring, resolve_link


def _executed_notebook():
    nb = nbformat.v4.new_notebook()
    nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {"state": {}}}
    title = nbformat.v4.new_markdown_cell("# A notebook")
    imports = nbformat.v4.new_code_cell(
        "from cso_tutorial.mapping import frontier_mask, OccupancyGrid\n"
        "import cso_tutorial.exploration as ex\n"
    )
    widget = nbformat.v4.new_code_cell("display(slider, out)")
    widget.outputs = [
        nbformat.v4.new_output(
            "display_data",
            data={
                book.WIDGET_MIME: {"model_id": "abc", "version_major": 2, "version_minor": 0},
                "text/plain": "IntSlider(value=0, max=9)",
            },
        ),
        nbformat.v4.new_output("display_data", data={"image/png": "iVBOR", "text/plain": "<Fig>"}),
    ]
    exercise = nbformat.v4.new_code_cell(
        "from cso_tutorial.mapping.exercises import check_cell_entropy\n\n"
        "def entropy(p):\n    raise NotImplementedError\n\n"
        "print(check_cell_entropy(entropy))\n"
    )
    nb.cells = [title, imports, widget, exercise]
    return nb


def test_prepare_notebook_widgets_exercises_and_source_box():
    nb = book.prepare_notebook(_executed_notebook(), "03_frontiers_and_entropy.ipynb")
    assert "widgets" not in nb.metadata
    kinds = [c.cell_type for c in nb.cells]
    # title, source box, imports, widget cell, exercise hint, exercise
    assert kinds == ["markdown", "markdown", "code", "code", "markdown", "code"]
    box = nb.cells[1].source
    assert box.startswith(":::{admonition} The library's source of this notebook\n:class: seealso")
    assert (
        "`cso_tutorial/mapping/frontiers.py`: `cso_tutorial.mapping.frontiers.frontier_mask`" in box
    )
    assert (
        "`cso_tutorial/mapping/occupancy.py`: `cso_tutorial.mapping.occupancy.OccupancyGrid`" in box
    )
    assert "- `cso_tutorial/exploration/`\n" in box
    widget_outputs = nb.cells[3].outputs
    assert len(widget_outputs) == 2
    assert book.WIDGET_MIME not in widget_outputs[0]["data"]
    assert "IntSlider" in widget_outputs[0]["data"]["text/markdown"]
    assert "The figures below are its frames" in widget_outputs[0]["data"]["text/markdown"]
    assert "image/png" in widget_outputs[1]["data"]  # the static frame stays
    hint = nb.cells[4].source
    assert "`cso_tutorial.mapping.exercises.check_cell_entropy`" in hint
    assert "`solutions/03_frontiers_and_entropy.py`" in hint


def test_exercise_hint_only_for_stubs_with_a_checker():
    assert book.exercise_hint("print(check_x(f))", "a.ipynb") == ""
    assert book.exercise_hint("def f():\n    raise NotImplementedError\n", "a.ipynb") == ""
    assert "`check_x`" in book.exercise_hint(
        "def f():\n    raise NotImplementedError\nprint(check_x(f))\n", "a.ipynb"
    )


def test_landing_page_links(tmp_path):
    root, src = tmp_path / "repo", tmp_path / "src"
    (root / "data" / "figures").mkdir(parents=True)
    (root / "data" / "figures" / "a.gif").write_bytes(b"GIF89a")
    (root / "data" / "runs").mkdir()
    (root / "data" / "runs" / "commands.txt").write_text("x")
    readme = (
        "![pic](data/figures/a.gif) [nb](notebooks/00_overview.ipynb) "
        "[data/runs](data/runs) [the commands](data/runs/commands.txt) "
        "[web](https://example.org/x) [code](cso_tutorial/cso/ppo.py)"
    )
    page = book.landing_page(readme, root, src)
    assert page == (
        "![pic](data/figures/a.gif) [nb](notebooks/00_overview.ipynb) "
        "`data/runs` [the commands](data/runs/commands.txt) "
        "[web](https://example.org/x) `cso_tutorial/cso/ppo.py`"
    )
    assert (src / "data" / "figures" / "a.gif").read_bytes() == b"GIF89a"
    assert (src / "data" / "runs" / "commands.txt").is_file()


def test_select_notebooks(tmp_path):
    paths = [tmp_path / "02_a.ipynb", tmp_path / "05_b.ipynb"]
    assert book.select_notebooks(paths, None) == paths
    assert book.select_notebooks(paths, ["05"]) == paths[1:]
    with pytest.raises(ValueError, match="--notebooks: no notebook starts with 07"):
        book.select_notebooks(paths, ["07"])


def test_source_links_resolve_to_viewcode_or_api():
    def has(name, qualname=""):
        return name != "cso_tutorial.settings" and qualname != "undocumented"

    assert resolve_link("cso_tutorial/mapping/frontiers.py", has) == (
        "_modules/cso_tutorial/mapping/frontiers",
        "",
    )
    assert resolve_link("cso_tutorial.mapping.frontiers.frontier_mask", has) == (
        "_modules/cso_tutorial/mapping/frontiers",
        "frontier_mask",
    )
    # Re-exported by the package: linked where it is defined.
    assert resolve_link("cso_tutorial.mapping.frontier_mask", has)[0] == (
        "_modules/cso_tutorial/mapping/frontiers"
    )
    assert resolve_link("cso_tutorial/world/", has) == (
        "api/cso_tutorial.world",
        "module-cso_tutorial.world",
    )
    # A package's __init__.py is the package (its API page), never a module named __init__.
    assert resolve_link("cso_tutorial/__init__.py", has) == (
        "api/cso_tutorial",
        "module-cso_tutorial",
    )
    assert resolve_link("cso_tutorial/navigation/__init__.py", has) == (
        "api/cso_tutorial.navigation",
        "module-cso_tutorial.navigation",
    )
    # No source page: the API page's module entry.
    assert resolve_link("cso_tutorial/settings.py", has) == (
        "api/cso_tutorial.settings",
        "module-cso_tutorial.settings",
    )
    assert resolve_link("cso_tutorial.mapping.no_such_name", has) is None
    # A function without an anchor on its source page: the page itself.
    undocumented = lambda n, q="": q != "frontier_mask" and has(n, q)  # noqa: E731
    assert resolve_link("cso_tutorial.mapping.frontiers.frontier_mask", undocumented) == (
        "_modules/cso_tutorial/mapping/frontiers",
        "",
    )
    assert resolve_link("numpy.ndarray", has) is None
    assert resolve_link("cso_tutorial is great", has) is None


def test_markdown_docstring_tables_become_literal_blocks():
    lines = ["Intro.", "", "## Action Space", "", "| a | b |", "|---|---|", "| 1 | 2 |", "After."]
    markdown_docstring(None, "class", "X", None, {}, lines)
    assert lines == [
        "Intro.",
        "",
        ".. rubric:: Action Space",
        "",
        "",
        "::",
        "",
        "    | a | b |",
        "    |---|---|",
        "    | 1 | 2 |",
        "",
        "After.",
    ]


def test_site_folder_must_be_new_empty_or_an_earlier_site(tmp_path):
    assert book.check_site_dir(tmp_path / "new").folder == tmp_path / "new"
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "thesis.tex").write_text("keep me")
    with pytest.raises(ValueError, match=r"is not empty \(it holds thesis.tex\)"):
        book.check_site_dir(busy)
    # A working folder of the book's name does not make the folder a site (issue: `.book` in a
    # thesis folder once let the build unlink every other entry).
    (busy / book.WORK).mkdir()
    with pytest.raises(ValueError, match=r"is not empty \(it holds thesis.tex\)"):
        book.check_site_dir(busy)
    assert (busy / "thesis.tex").read_text() == "keep me"


def _pages(folder, names):
    for name in names:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(name)


def test_a_rebuild_replaces_only_the_pages_an_earlier_build_wrote(tmp_path):
    site_dir = tmp_path / "site"
    html = tmp_path / "html"
    _pages(html, ["index.html", "old.html", "_static/a.css"])
    book.replace_site(html, book.check_site_dir(site_dir))
    (site_dir / "my_notes.txt").write_text("keep me")
    (site_dir / "_static" / "mine.css").write_text("keep me too")
    _pages(html, ["index.html", "_static/a.css", "new.html"])
    book.replace_site(html, book.check_site_dir(site_dir))
    files = sorted(p.relative_to(site_dir).as_posix() for p in site_dir.rglob("*") if p.is_file())
    assert files == [
        ".cso-manifest.json",
        "_static/a.css",
        "_static/mine.css",
        "index.html",
        "my_notes.txt",
        "new.html",
    ]
    assert (site_dir / "my_notes.txt").read_text() == "keep me"


def test_a_build_never_overwrites_a_file_no_build_wrote(tmp_path):
    site_dir = tmp_path / "site"
    html = tmp_path / "html"
    _pages(html, ["index.html"])
    book.replace_site(html, book.check_site_dir(site_dir))
    (site_dir / "about.html").write_text("the user's page")
    _pages(html, ["index.html", "about.html"])
    with pytest.raises(ValueError, match="about.html was not written by an earlier build"):
        book.replace_site(html, book.check_site_dir(site_dir))
    assert (site_dir / "about.html").read_text() == "the user's page"
    assert (site_dir / "index.html").is_file()
