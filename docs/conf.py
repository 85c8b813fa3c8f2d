"""Sphinx configuration of the slidingmode documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html`` (warnings are errors). Needs the ``docs`` extra. Works
offline: the theme is pydata-sphinx-theme (assets bundled), MathJax 3.2.2 comes from the sphinx-mathjax-offline
package and is copied next to the pages, and intersphinx is not used (cross-project names are plain links).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import slidingmode  # noqa: E402

project = "slidingmode"
author = "the slidingmode developers"
copyright = "the slidingmode developers, MIT licence"
release = slidingmode.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 files in _static/mathjax (no CDN)
    "numpydoc",
    "sphinxarg.ext",
    "smdocs",  # this project's generators: parameter tables, scenario gallery, citation links
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "_generated/*.part.md"]
root_doc = "index"

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

nitpicky = False
suppress_warnings = ["myst.header"]

html_theme = "pydata_sphinx_theme"
html_title = f"slidingmode {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
# The model pages carry long equations, and single pages have no siblings to list: no left sidebar there (the
# navbar and the page's own table of contents on the right remain).
html_sidebars = {"models/*": [], "index": [], "_generated/parameters": [], "reference/*": []}
html_static_path = ["_static"]
html_css_files = ["slidingmode.css"]
html_show_sourcelink = False

# The guide's ```pycon blocks are run as doctests by tests/test_docs.py (not by the docs build, which never
# simulates).

import smdocs  # noqa: E402

# Generated pages (parameter tables, scenario gallery, API module pages) are written now, before Sphinx
# collects the sources. Figures and measured checks come from a quick run's output if one exists.
smdocs.generate(os.environ.get("SLIDINGMODE_DOCS_QUICK", str(HERE.parent / "out" / "quick")))
templates_path = ["_templates"]
