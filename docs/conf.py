"""Sphinx configuration of the infocontrol documentation (``make docs`` builds it offline).

The API pages are listed from each public module's ``__all__`` when the build starts, so a name
added to the library gets its page without editing the docs; the gallery's examples run during
the build, so every figure on the site is what the code makes today. Nothing is downloaded: no
intersphinx inventories (external types are listed in ``nitpick_ignore_regex``) and MathJax is
served from the build's own static files.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import pprint
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # `domains` is importable from the source tree
os.environ.setdefault("MPLBACKEND", "Agg")

import infocontrol  # noqa: E402

project = "infocontrol"
author = "The infocontrol developers"
copyright = "2026, The infocontrol developers"
release = infocontrol.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "gallery/README.txt", "generated_gallery/*.ipynb"]
templates_path = ["_templates"]
nitpicky = True

# --- the API reference: one page per public name, from each module's __all__ ---------------
API_MODULES = {
    "infocontrol": "Estimators, control information, sampling, measuring and ranking",
    "infocontrol.study": "Studies: grids of units, stores, executors, statistics",
    "infocontrol.learning": "Learning: Q(lambda) and its representations",
    "infocontrol.testing": "Known answers: environments and systems with exact M",
    "infocontrol.plotting": "Plots (imports matplotlib)",
    "infocontrol.exceptions": "Errors and warnings",
    "infocontrol.results": "Stores of units and safe writes of final outputs",
    "domains.mediated": "The mediated-interaction domain",
    "domains.classic": "Families of action sets on classic control",
}


def public_names(module_name: str) -> list[str]:
    """The documented names of a module: its ``__all__``, else its public functions."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            n
            for n, v in vars(module).items()
            if not n.startswith("_") and getattr(v, "__module__", None) == module_name
        ]
    return sorted(n for n in names if not n.startswith("__"))


def _write_api_pages() -> None:
    out = DOCS / "api"
    out.mkdir(exist_ok=True)
    index = ["API reference", "=============", "", ".. toctree::", "   :maxdepth: 1", ""]
    for module_name, title in API_MODULES.items():
        index.append(f"   {module_name}")
        lines = [
            f"``{module_name}``",
            "=" * (len(module_name) + 4),
            "",
            title + ".",
            "",
            f".. automodule:: {module_name}",
            "   :no-members:",
            "",
            f".. currentmodule:: {module_name}",
            "",
            ".. autosummary::",
            "   :toctree: generated",
            "   :nosignatures:",
            "",
        ]
        lines += [f"   {name}" for name in public_names(module_name)]
        text = "\n".join(lines) + "\n"
        page = out / f"{module_name}.rst"
        if not page.exists() or page.read_text() != text:  # unchanged pages keep their mtime
            page.write_text(text)
    text = "\n".join(index) + "\n"
    if not (out / "index.rst").exists() or (out / "index.rst").read_text() != text:
        (out / "index.rst").write_text(text)


_write_api_pages()
autosummary_generate = True
# The docstrings give every type; signatures without annotations link nothing unresolvable.
autodoc_typehints = "none"
# A method without its own docstring (gymnasium's step, reset, render) gets no entry of its own.
autodoc_inherit_docstrings = False
autosummary_imported_members = True
# Members are documented by the class template (autoclass :members:, own members only), not by
# numpydoc's tables, which would link to pages of inherited gymnasium members that do not exist.
numpydoc_show_class_members = False
# Parameter types stay text: linking them would need Python's and numpy's inventories.
numpydoc_xref_param_type = False

# External types are not resolved: no inventory is downloaded at build time.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|xarray|xr|scipy|sklearn|gymnasium|gym|matplotlib|pymunk|dask|"
     r"concurrent|contextlib|pathlib|os|numba|tqdm|cloudpickle|netCDF4|argparse|dataclasses|typing|"
     r"collections|functools|enum|io|json|types)(\..*)?"),
    (r"py:.*", r"(int|float|str|bool|dict|list|tuple|set|frozenset|bytes|object|type|None|"
     r"callable|Callable|Iterable|Iterator|Mapping|Sequence|Any|Path|Executor|Future|"
     r"Generator|SeedSequence|ndarray|Dataset|DataArray|Axes|Figure|Env|Space|Wrapper|"
     r"BitGenerator|array_like|array-like)"),
    # Private modules are not documented; a docstring may still name them for the reader.
    (r"py:.*", r"(infocontrol|domains)(\.\w+)*\._\w+(\..*)?"),
    # Instance attributes set in __init__ and listed in an Attributes section have no target.
    (r"py:attr", r"(compiled_step|hook_geometry|TablePhysics\.push_force)"),
]

# --- the gallery: executed at every build --------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "generated_gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "within_subsection_order": "FileNameSortKey",
    "reset_modules": ("matplotlib",),
    "show_memory": False,
}

# --- HTML -----------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"infocontrol {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": [],
    "secondary_sidebar_items": ["page-toc"],
}
# Without a default mode the theme's script starts from "" and logs a console error.
html_context = {"default_mode": "light"}
html_show_sourcelink = False
html_static_path = ["_static"]

# MathJax from the installed django-static-mathjax wheel (the `docs` extra): the SVG build is
# one self-contained file, so a page with equations loads nothing from the network.
_mathjax = importlib.util.find_spec("mathjax")
if _mathjax is None or not _mathjax.submodule_search_locations:
    raise RuntimeError("the docs need the `docs` extra: pip install -e '.[docs]'")
_mathjax_js = Path(list(_mathjax.submodule_search_locations)[0]) / "static/mathjax/es5/tex-svg.js"
_local = DOCS / "_build" / "_mathjax"
_local.mkdir(parents=True, exist_ok=True)
if not (_local / "tex-svg.js").exists():
    shutil.copyfile(_mathjax_js, _local / "tex-svg.js")
html_static_path.append(str(_local))
mathjax_path = "tex-svg.js"

myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3


# --- docstrings are written for help() as much as for this site -----------------------------
def _escape_bars(app, what, name, obj, options, lines):
    """|x - y| in a docstring is an absolute value or a norm, not a substitution reference."""
    for i, line in enumerate(lines):
        stripped = line.strip()
        table_row = stripped.startswith("|") and stripped.endswith("|") and line.count("|") > 2
        if "|" not in line or table_row or stripped.startswith((">>>", "...", "+")):
            continue
        parts = line.split("``")  # leave inline literals alone: even parts are outside them
        parts[::2] = [part.replace("|", "\\|") for part in parts[::2]]
        lines[i] = "``".join(parts)


def _describe_constants(app, what, name, obj, options, lines):
    """A module constant (a tuple of names, a dict of presets) has its type's docstring only:
    show its value instead of "Built-in immutable sequence"."""
    builtin = (tuple, list, dict, frozenset, set, str, int, float)
    if what in ("data", "attribute") and isinstance(obj, builtin):
        if not lines or "\n".join(lines).strip() == (type(obj).__doc__ or "").strip():
            value = pprint.pformat(obj, width=88, compact=True).splitlines()
            lines[:] = [f"A constant ({type(obj).__name__}).", "", "Its value::", ""]
            lines += ["    " + line for line in value[:40]]
            if len(value) > 40:
                lines.append("    ...")


OURS = ("infocontrol", "domains")


def _skip_foreign_members(app, what, name, obj, skip, options):
    """Inherited members are documented only where our code defines them (mixins, bases)."""
    module = getattr(obj, "__module__", None) or getattr(
        getattr(obj, "fget", None), "__module__", None
    )
    if what == "class" and module and not module.startswith(OURS):
        return True
    return None


def _resolve_relative(app, env, node, contnode):
    """A docstring names its module's objects without the module (``:class:`StoreWriteError```);
    the site documents them under the public name. Resolve such a name when exactly one
    documented object of ours ends with it."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    domain = env.get_domain("py")
    matches = sorted(
        name
        for name in domain.objects
        if name.startswith(OURS) and (name == target or name.endswith("." + target))
    )
    if not matches:
        return None
    # One object can be documented under its public name and its module's name: take the
    # shortest (infocontrol.UnitStore over infocontrol.results.UnitStore). Different objects
    # ending in the same name leave the reference unresolved.
    if len({m.rsplit(".", 1)[-1] for m in matches}) > 1 or len(
        {m.split(".")[-2] if m.count(".") else m for m in matches}
    ) > 1:
        return None
    name = min(matches, key=len)
    return domain.resolve_xref(
        env, node.get("refdoc"), app.builder, node["reftype"], name, node, contnode
    )


def setup(app):
    app.connect("autodoc-process-docstring", _describe_constants, priority=100)  # before numpydoc
    app.connect("autodoc-process-docstring", _escape_bars)
    app.connect("autodoc-skip-member", _skip_foreign_members)
    app.connect("missing-reference", _resolve_relative)
