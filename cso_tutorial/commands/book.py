"""``python -m cso_tutorial book``: the course as a static website, from the executed notebooks.

Sphinx with MyST-NB and the book theme, all pure Python and pinned in ``docs.txt`` (kept out of
``environment.txt`` so the course's own install stays small). Jupyter Book 1 is a thin layer over
exactly these packages; Jupyter Book 2 builds with a Node.js tool, and this course stays Python
only. The build:

1. executes every notebook once, in notebook order, with the course's kernel (``--jobs`` at a
   time); an executed copy is kept under ``OUT/.book/executed`` with a key of the notebook, the
   library's source and the shipped data, and reused while none of them changes (``--force``
   re-executes). A cell that raises stops the build, naming the notebook;
2. prepares each executed notebook for a static page (:func:`prepare_notebook`): a widget's
   output becomes a note that points at the static frames the notebook draws beside it (a widget
   needs a live kernel), each exercise cell gets a box saying how to check it, and a box after
   the title lists the library's source of every concept the notebook imports;
3. writes the landing page from the README (what the course is, the two papers, the picture and
   the generated results tables; :func:`landing_page`), an API page per package with the source of
   every module, and runs Sphinx into ``OUT``. Math is typeset by a MathJax copy shipped inside
   the site, so a page needs no network access at view time.

Inline code in any page that names the library (``cso_tutorial/mapping/frontiers.py``,
``cso_tutorial.cso.ppo``) becomes a link to that source (:mod:`.book_sphinx`).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import importlib
import os
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from ..files import ReplacedFolder, atomic_write_text, folder_lock
from ..parallel import Executor
from ..settings import data_dir, repo_root

#: What the site needs beyond the course's own packages.
DOCS_REQUIREMENTS = "docs.txt"
#: Widget output, which only a live kernel can draw.
WIDGET_MIME = "application/vnd.jupyter.widget-view+json"
#: Working folder inside ``--out`` (executed notebooks, the Sphinx source tree, doctrees).
WORK = ".book"
#: Markdown links and images: ``[text](target)`` and ``![alt](target)``.
LINK = re.compile(r"(?P<bang>!?)\[(?P<text>[^\]]*)\]\((?P<target>[^)\s]+)\)")
#: A widget's place on a static page.
WIDGET_NOTE = (
    "*An interactive widget ({name}) is here when the notebook runs in Jupyter; a static page "
    "cannot move it.{frames}*"
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "book",
        help="build the course website from the executed notebooks",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--out", default="site", help="folder of the built site (default: site)")
    p.add_argument("--jobs", type=int, default=2, help="notebooks executed at once (default: 2)")
    p.add_argument("--timeout", type=int, default=600, help="seconds a cell may run (default: 600)")
    p.add_argument("--force", action="store_true", help="re-execute every notebook")
    p.add_argument(
        "--notebooks",
        nargs="+",
        metavar="NAME",
        help="build only the notebooks whose names start with these (default: all), e.g. 02 05",
    )
    p.set_defaults(func=run)


def notebooks() -> list[Path]:
    """The course's notebooks in course order (their names sort in that order)."""
    return sorted((repo_root() / "notebooks").glob("*.ipynb"))


def select_notebooks(sources: list[Path], prefixes: list[str] | None) -> list[Path]:
    """The notebooks whose names start with one of ``prefixes`` (all when None)."""
    if not prefixes:
        return sources
    chosen = [p for p in sources if any(p.name.startswith(x) for x in prefixes)]
    unknown = [x for x in prefixes if not any(p.name.startswith(x) for p in sources)]
    if unknown:
        names = ", ".join(p.stem for p in sources)
        raise ValueError(
            f"--notebooks: no notebook starts with {', '.join(unknown)} (notebooks: {names})"
        )
    return chosen


def _require_docs_packages() -> None:
    missing = []
    for module in ("sphinx", "myst_nb", "sphinx_book_theme", "nbclient"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise ValueError(
            f"the book needs {', '.join(missing)}: install the site's packages with "
            f"`pip install -r {DOCS_REQUIREMENTS}` (beside environment.txt)"
        )


def run(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    if args.timeout < 1:
        raise ValueError(f"--timeout must be at least 1 second, got {args.timeout}")
    _require_docs_packages()
    site = check_site_dir(args.out)
    sources = select_notebooks(notebooks(), args.notebooks)
    with folder_lock(site.folder, "book"):
        work = site.folder / WORK
        executed = execute_all(sources, work / "executed", args.jobs, args.timeout, args.force)
        src = write_source_tree(work / "source", executed)
        build_html(src, site, work)
    print(f"site: {site.folder / 'index.html'} ({len(sources)} notebooks)")
    return 0


def check_site_dir(path: str | Path) -> ReplacedFolder:
    """``--out``: a new or empty folder, or one an earlier build made (its manifest lists the
    site's files, which a rebuild replaces; a file a user added there stays)."""
    return ReplacedFolder(path, "book", keep=(WORK,))


# -- 1. execution ---------------------------------------------------------------------------


def inputs_digest() -> str:
    """What every executed copy depends on besides its notebook: the library's source (its
    bytes) and the shipped data (names, sizes and modification times)."""
    h = hashlib.sha256()
    package = repo_root() / "cso_tutorial"
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    for path in sorted(p for p in data_dir().rglob("*") if p.is_file()):
        stat = path.stat()
        h.update(f"{path.relative_to(data_dir())}:{stat.st_size}:{stat.st_mtime_ns}".encode())
    return h.hexdigest()


def execution_key(notebook: Path, inputs: str) -> str:
    """The key of an executed copy: the notebook's bytes and :func:`inputs_digest`."""
    return hashlib.sha256(notebook.read_bytes() + inputs.encode()).hexdigest()


def _execute_one(source: str, target: str, timeout: int) -> str:
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(source, as_version=4)
    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(Path(source).parent)}},
    )
    # Figures inline, as in Jupyter, whatever backend the caller's shell sets (CI sets Agg): the
    # kernel inherits this process's environment, which is restored after.
    backend = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    try:
        client.execute()
    except CellExecutionError as err:
        raise RuntimeError(f"{Path(source).name}: a cell raised:\n{err}") from None
    finally:
        if backend is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = backend
    atomic_write_text(Path(target), nbformat.writes(nb))
    return target


@dataclass(frozen=True)
class NotebookJob:
    """One notebook to execute in a worker: its path, its executed copy's, the cell timeout."""

    source: str
    target: str
    timeout: int


def _execute_job(job: NotebookJob) -> tuple[str, str | None]:
    """``(source, None)`` once the notebook ran into its copy, or ``(source, the error)``."""
    try:
        _execute_one(job.source, job.target, job.timeout)
    except RuntimeError as err:
        return job.source, str(err)
    return job.source, None


def execute_all(
    sources: list[Path], folder: Path, jobs: int, timeout: int, force: bool
) -> list[Path]:
    """Execute each notebook into ``folder`` (or reuse its up-to-date copy); the copies' paths."""
    folder.mkdir(parents=True, exist_ok=True)
    todo, targets = [], []
    inputs = inputs_digest()
    for source in sources:
        target = folder / source.name
        stamp = target.with_suffix(".key")
        key = execution_key(source, inputs)
        targets.append(target)
        if force or not target.is_file() or not stamp.is_file() or stamp.read_text() != key:
            todo.append((source, target, stamp, key))
        else:
            print(f"book: {source.name} unchanged, reusing its executed copy")
    stamps = {str(source): (stamp, key) for source, _, stamp, key in todo}
    notebook_jobs = [NotebookJob(str(s), str(t), timeout) for s, t, _, _ in todo]
    failed = []
    for source, error in Executor(workers=jobs).imap_unordered(_execute_job, notebook_jobs):
        if error is not None:
            print(f"error: {error}", file=sys.stderr)
            failed.append(Path(source).name)
            continue
        stamp, key = stamps[source]
        atomic_write_text(stamp, key)
        print(f"book: executed {Path(source).name}")
    if failed:
        raise ValueError(f"{', '.join(sorted(failed))} does not run; the site is not built")
    return targets


# -- 2. a static page per notebook ----------------------------------------------------------


def _imports(code: str) -> list[tuple[str, str]]:
    """``(module, name)`` of each ``from cso_tutorial.X import name`` (``(module, "")`` of each
    ``import cso_tutorial.X``) in ``code``."""
    try:
        tree = ast.parse(code)
    except SyntaxError:  # IPython magics
        return []
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cso_tutorial"):
            found += [(node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(a.name, "") for a in node.names if a.name.startswith("cso_tutorial")]
    return found


def defining_module(module: str, name: str) -> str:
    """The module that defines ``module.name`` (``module`` itself for data or a bare import)."""
    mod = importlib.import_module(module)
    if not name:
        return module
    obj = getattr(mod, name, None)
    if obj is None:  # a submodule imported by name
        return f"{module}.{name}"
    if hasattr(obj, "__file__") and hasattr(obj, "__name__"):
        return obj.__name__
    owner = getattr(obj, "__module__", None)
    return owner if isinstance(owner, str) and owner.startswith("cso_tutorial") else module


def source_box(nb) -> str:
    """Markdown: the library modules (and names) the notebook's code imports, as source links."""
    by_module: dict[str, list[str]] = {}
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for module, name in _imports(cell.source):
            owner = defining_module(module, name)
            names = by_module.setdefault(owner, [])
            if name and f"{owner}.{name}" not in names and not owner.endswith(f".{name}"):
                names.append(f"{owner}.{name}")
    if not by_module:
        return ""
    lines = []
    for owner in sorted(by_module):
        package = hasattr(importlib.import_module(owner), "__path__")
        path = owner.replace(".", "/") + ("/" if package else ".py")
        names = ", ".join(f"`{n}`" for n in sorted(by_module[owner]))
        lines.append(f"- `{path}`" + (f": {names}" if names else ""))
    return (
        ":::{admonition} The library's source of this notebook\n:class: seealso\n"
        "Every concept this notebook imports, where the library defines it:\n\n"
        + "\n".join(lines)
        + "\n:::\n"
    )


def exercise_hint(code: str, notebook: str) -> str:
    """Markdown: how to check an exercise cell (stubs that raise, ``check_*`` calls); "" if none."""
    if "raise NotImplementedError" not in code:
        return ""
    imported = {name: module for module, name in _imports(code) if name}
    checks = sorted(set(re.findall(r"\b(check_\w+)\s*\(", code)))
    if not checks:
        return ""
    named = ", ".join(f"`{imported[c]}.{c}`" if c in imported else f"`{c}`" for c in checks)
    return (
        ":::{admonition} Exercise: how to check it\n:class: tip\n"
        "Replace each `raise NotImplementedError` in the cell below with your code, then run the "
        f"cell. The checkers ({named}) compare your function with the library's own: they print "
        "*not attempted yet* while a stub still raises (as on this page), explain the first "
        "failing case of a wrong answer, and confirm a correct one. A reference solution is in "
        f"the repository's `solutions/{Path(notebook).stem}.py`.\n"
        ":::\n"
    )


def _widget_note(output, frames_follow: bool) -> dict | None:
    data = output.get("data", {})
    if WIDGET_MIME not in data:
        return None
    text = data.get("text/plain", "a widget")
    name = text.split("(", 1)[0].strip() or "a widget"
    frames = " The figures below are its frames, drawn by the cell." if frames_follow else ""
    return {
        "output_type": "display_data",
        "metadata": {},
        "data": {"text/markdown": WIDGET_NOTE.format(name=name, frames=frames)},
    }


def prepare_notebook(nb, notebook: str):
    """Make an executed notebook a static page (see the module docstring); returns it."""
    import nbformat

    nb.metadata.pop("widgets", None)
    cells = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            hint = exercise_hint(cell.source, notebook)
            if hint:
                cells.append(nbformat.v4.new_markdown_cell(hint))
            outputs = []
            given = cell.get("outputs", [])
            for k, output in enumerate(given):
                images = any("image/png" in o.get("data", {}) for o in given[k + 1 :])
                note = _widget_note(output, images)
                if note is None:
                    outputs.append(output)
                elif not outputs or outputs[-1] != nbformat.from_dict(note):
                    outputs.append(nbformat.from_dict(note))
            cell.outputs = outputs
        cells.append(cell)
        if i == 0:
            box = source_box(nb)
            if box:
                cells.append(nbformat.v4.new_markdown_cell(box))
    nb.cells = cells
    return nb


# -- 3. the source tree and Sphinx ----------------------------------------------------------


def _rewrite_link(match: re.Match, root: Path, src: Path) -> str:
    target = match.group("target")
    if re.match(r"^[a-z]+:", target) or target.startswith("#"):
        return match.group(0)
    path = target.split("#", 1)[0]
    file = root / path
    if path.endswith(".ipynb") or match.group("bang"):
        if file.is_file() and not path.endswith(".ipynb"):
            (src / path).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, src / path)
        return match.group(0)
    if path.endswith(".py") and path.startswith("cso_tutorial/"):
        return f"`{path}`"
    if file.is_file():
        (src / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(file, src / path)
        return match.group(0)
    # A folder of the repository: a page cannot open it; name it instead.
    text = match.group("text")
    return f"`{path}`" if text.strip("`") == path.rstrip("/") else f"{text} (`{path}`)"


def landing_page(readme: str, root: Path, src: Path) -> str:
    """The README as the site's landing page: images and files copied, folders named.

    Links to notebooks stay (they are pages); a link to an image or a file of the repository
    copies it into the site; a link to a folder, which a static site cannot show, becomes its
    name in code.
    """
    return LINK.sub(lambda m: _rewrite_link(m, root, src), readme)


def _modules() -> list[str]:
    import pkgutil

    import cso_tutorial

    names = ["cso_tutorial"]
    for info in pkgutil.walk_packages(cso_tutorial.__path__, "cso_tutorial."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            names.append(info.name)
    return sorted(names)


def api_pages(src: Path) -> list[str]:
    """One page per top-level package (its modules' documentation and source); their names."""
    groups: dict[str, list[str]] = {}
    for name in _modules():
        parts = name.split(".")
        groups.setdefault(".".join(parts[:2]), []).append(name)
    (src / "api").mkdir(parents=True, exist_ok=True)
    pages = []
    for group, members in sorted(groups.items()):
        lines = [f"# `{group}`", ""]
        for name in members:
            if name != group:
                lines += [f"## `{name}`", ""]
            # A package's page shows its docstring; its members are documented where defined.
            package = hasattr(importlib.import_module(name), "__path__")
            options = "" if package else "   :members:\n   :show-inheritance:\n"
            lines += ["```{eval-rst}", f".. automodule:: {name}", options + "```", ""]
        (src / "api" / f"{group}.md").write_text("\n".join(lines))
        pages.append(f"api/{group}")
    return pages


CONF = """# Generated by `python -m cso_tutorial book`; edit cso_tutorial/commands/book.py instead.
project = "cso_tutorial"
author = "the cso_tutorial authors"
extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx-mathjax-offline",
    "cso_tutorial.commands.book_sphinx",
]
# A module's source page links each definition back to where the module itself documents it;
# following a name re-exported by a facade (navigation/envs.py, exploration/env.py) would give
# the definitions of the real module the facade's anchors, which do not exist.
viewcode_follow_imported_members = False
nb_execution_mode = "off"
nb_render_markdown_format = "myst"
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
html_theme = "sphinx_book_theme"
html_title = "cso_tutorial"
html_favicon = "favicon.png"
html_theme_options = {"home_page_in_toc": True, "show_toc_level": 2}
# The theme's colour mode when a reader has chosen none (without it, its script logs an error).
html_context = {"default_mode": "auto"}
html_last_updated_fmt = None
autodoc_member_order = "bysource"
autodoc_inherit_docstrings = False  # gymnasium's and torch's own docstrings are theirs to render
napoleon_use_ivar = True  # "Attributes:" as fields, not a second entry beside autodoc's
autodoc_typehints = "description"
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
suppress_warnings = ["myst.header", "myst.xref_missing", "misc.highlighting_failure"]
"""


def favicon(path: Path) -> None:
    """A 32 x 32 icon: a robot's disc and its scan fan (browsers ask for one on every site)."""
    from PIL import Image, ImageDraw

    img = Image.new("RGBA", (32, 32), (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    draw.pieslice((2, 2, 30, 30), -60, 60, fill=(255, 160, 40, 200))
    draw.ellipse((9, 9, 23, 23), fill=(31, 119, 180, 255))
    img.save(path)


def write_source_tree(src: Path, executed: list[Path]) -> Path:
    """Sphinx's source folder: conf.py, the landing page, the prepared notebooks, the API pages."""
    import nbformat

    root = repo_root()
    if src.exists():
        shutil.rmtree(src)
    (src / "notebooks").mkdir(parents=True)
    (src / "conf.py").write_text(CONF)
    favicon(src / "favicon.png")
    for path in executed:
        nb = prepare_notebook(nbformat.read(path, as_version=4), path.name)
        nbformat.write(nb, src / "notebooks" / path.name)
    pages = [f"notebooks/{p.stem}" for p in executed] + api_pages(src)
    landing = landing_page((root / "README.md").read_text(), root, src)
    toctree = "\n".join(
        [
            "",
            "```{toctree}",
            ":hidden:",
            ":caption: The course",
            "",
            *[p for p in pages if p.startswith("notebooks/")],
            "```",
            "",
            "```{toctree}",
            ":hidden:",
            ":caption: The library",
            "",
            *[p for p in pages if p.startswith("api/")],
            "```",
            "",
        ]
    )
    (src / "index.md").write_text(landing + toctree)
    return src


def build_html(src: Path, site: ReplacedFolder, work: Path) -> None:
    """Run Sphinx's HTML builder from ``src``, from scratch, and put the site in ``site``.

    Sphinx writes into ``work/html`` (MyST-NB keeps its own files beside that folder, inside the
    working folder) and the finished pages then replace the previous build's files (those its
    manifest lists; nothing else in the folder is touched): a failed build leaves the previous
    site as it was. From scratch, because Sphinx's incremental build keeps a source page whose
    module did not change, even when the theme's settings did.

    Raises:
        ValueError: Sphinx failed, or :func:`replace_site` refused.
    """
    from sphinx.cmd.build import build_main

    html, doctrees = work / "html", work / "doctrees"
    for folder in (html, doctrees):
        shutil.rmtree(folder, ignore_errors=True)
    code = build_main(["-b", "html", "-q", "-d", str(doctrees), str(src), str(html)])
    if code:
        raise ValueError(f"Sphinx failed (exit {code}) on the source in {src}; see above")
    replace_site(html, site)


def replace_site(html: Path, site: ReplacedFolder) -> None:
    """Move the built pages in ``html`` into ``site`` in place of the previous build's files.

    Raises:
        ValueError: a new page would overwrite a file that no build wrote (naming it), before the
            previous site is touched.
    """
    pages = sorted(p.relative_to(html) for p in html.rglob("*") if p.is_file())
    built_before = set(site.old)
    for page in pages:
        if (site.folder / page).exists() and page.as_posix() not in built_before:
            raise ValueError(
                f"--out: {site.folder / page} was not written by an earlier build; the new site "
                "would overwrite it, so move it away or give another folder"
            )
    site.clear()
    for page in pages:
        os.replace(html / page, site.path(page))
    site.commit()
