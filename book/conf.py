"""Sphinx configuration of the workbook's book (``make book``; sources assembled by book/build.py).

The notebooks are rendered as ``make run`` executed them: myst-nb executes nothing.
"""

import types
from pathlib import Path

import softact

project = "softact"
author = "the softact authors"
copyright = "2026, the softact authors"
release = version = softact.__version__

extensions = [
    "myst_nb",                      # the executed notebooks and the Markdown pages
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",       # a page per module of lib/softact
    "numpydoc",                     # the docstrings' NumPy sections
    "sphinx-mathjax-offline",       # MathJax 3 copied into the book: no CDN, works offline
]
templates_path = [str(Path(__file__).resolve().parent / "_templates")]  # absolute: autosummary
# reads it relative to the sources (assembled elsewhere), Sphinx relative to this folder
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
root_doc = "index"

# never a second execution: the outputs are make run's
nb_execution_mode = "off"
nb_merge_streams = True
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
suppress_warnings = ["myst.header"]  # the notebooks' and docs' own heading levels

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "member-order": "bysource",
                           "ignore-module-all": True}  # each object on the page of the module defining it
autodoc_typehints = "none"           # numpydoc's Parameters give the types
numpydoc_show_class_members = False  # autodoc's :members: documents them once
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

html_theme = "alabaster"
html_title = f"softact {release}"
html_static_path = []
html_favicon = "favicon.svg"          # a hysteresis loop; without one browsers ask for /favicon.ico
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
html_theme_options = {"description": "hysteresis-aware control of soft pneumatic actuators",
                      "page_width": "1440px", "sidebar_width": "260px",
                      "body_max_width": "none"}  # the report's wide tables and the notebooks' code
html_show_sourcelink = False
html_copy_source = False


def _skip_type_aliases(app, what, name, obj, skip, options):
    """Leave out type aliases (``Row = tuple[...]``): autodoc takes them for classes and fails on
    their signatures; the functions using them say what they are."""
    return True if isinstance(obj, types.GenericAlias) else None


def setup(app):
    app.connect("autodoc-skip-member", _skip_type_aliases)
