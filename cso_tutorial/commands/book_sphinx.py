"""The Sphinx extension of ``python -m cso_tutorial book``: inline code that names the library links
to its source.

On every page, inline code that is a path in the package (``cso_tutorial/mapping/frontiers.py``,
``cso_tutorial/world/``) or a dotted name in it (``cso_tutorial.cso.ppo``,
``cso_tutorial.mapping.frontiers.frontier_mask``) becomes a link: a module to its highlighted
source page (Sphinx's ``viewcode``), a function or class to its definition there, a package to its
API page. Names that do not resolve stay plain code.
"""

from __future__ import annotations

import importlib
import inspect
import re

#: Inline code this extension links.
PATH = re.compile(r"cso_tutorial(?:/\w+)*(?:\.py|/)?")
DOTTED = re.compile(r"cso_tutorial(?:\.\w+)*")


def _api(module: str) -> tuple[str, str]:
    top = ".".join(module.split(".")[:2])
    return f"api/{top}", f"module-{module}"


def resolve_link(text: str, has_source) -> tuple[str, str] | None:
    """``(page, anchor)`` of the source ``text`` names, or None.

    ``has_source(module, qualname="")`` says whether ``viewcode`` made a source page for
    ``module`` (with an anchor for ``qualname``); without one, a name links to its module's entry
    on the API page.
    """
    if PATH.fullmatch(text) and ("/" in text or text == "cso_tutorial"):
        dotted = text.removesuffix(".py").rstrip("/").replace("/", ".")
    elif DOTTED.fullmatch(text):
        dotted = text
    else:
        return None
    dotted = dotted.removesuffix(".__init__")  # a package's __init__.py is the package
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        name = ".".join(parts[:cut])
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        obj = module
        for attr in parts[cut:]:
            obj = getattr(obj, attr, None)
            if obj is None:
                return None
        break
    else:
        return None
    if inspect.ismodule(obj):
        if hasattr(obj, "__path__") or not has_source(obj.__name__):  # a package: its API page
            return _api(obj.__name__)
        return "_modules/" + obj.__name__.replace(".", "/"), ""
    owner = (
        getattr(obj, "__module__", "") if inspect.isclass(obj) or inspect.isfunction(obj) else ""
    )
    if owner.startswith("cso_tutorial") and has_source(owner):
        anchor = obj.__qualname__ if has_source(owner, obj.__qualname__) else ""
        return "_modules/" + owner.replace(".", "/"), anchor
    # Data, or no source page: the module that holds it.
    if has_source(module.__name__) and not hasattr(module, "__path__"):
        return "_modules/" + module.__name__.replace(".", "/"), ""
    return _api(module.__name__)


def link_library_code(app, doctree, docname) -> None:
    """``doctree-resolved``: wrap each resolvable literal in a reference to its source."""
    from docutils import nodes

    if app.builder.format != "html":
        return
    modules = getattr(app.env, "_viewcode_modules", {})

    def has_source(name: str, qualname: str = "") -> bool:
        # viewcode's entry: (code, tags, used, refname); ``used`` holds the documented objects,
        # the only ones its page has an anchor for.
        entry = modules.get(name)
        return bool(entry) and (not qualname or qualname in entry[2])

    for literal in list(doctree.findall(nodes.literal)):
        if isinstance(literal.parent, nodes.reference):
            continue
        target = resolve_link(literal.astext(), has_source)
        if target is None:
            continue
        page, anchor = target
        uri = app.builder.get_relative_uri(docname, page) + (f"#{anchor}" if anchor else "")
        ref = nodes.reference("", "", internal=True, refuri=uri, classes=["library-source"])
        literal.replace_self(ref)
        ref.append(literal)


def markdown_docstring(app, what, name, obj, options, lines) -> None:
    """``autodoc-process-docstring``: the Markdown of gymnasium-style env docstrings as reST.

    ``## Heading`` lines become rubrics and a Markdown pipe table becomes a literal block, so the
    docstring reads the same in the code and on the page.
    """
    out: list[str] = []
    in_table = False
    for line in lines:
        stripped = line.strip()
        is_row = stripped.startswith("|") and stripped.endswith("|")
        if is_row and not in_table:
            out += ["::", ""]
        elif in_table and not is_row:
            out.append("")
        in_table = is_row
        if stripped.startswith("## "):
            out += [f".. rubric:: {stripped[3:]}", ""]
        else:
            out.append(f"    {line}" if is_row else line)
    lines[:] = out


def setup(app):
    app.connect("doctree-resolved", link_library_code)
    app.connect("autodoc-process-docstring", markdown_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
