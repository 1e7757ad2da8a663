"""Sphinx configuration of the neurospike documentation (built by tools/test.sh with -W)."""

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("NEUROSPIKE_NO_PROGRESS", "1")

project = "neurospike"
author = "the neurospike developers"
copyright = "2026, the neurospike developers"
try:
    from importlib.metadata import version as _version

    release = _version("neurospike")
except Exception:  # pragma: no cover
    release = "unknown"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax 3 copied into _static/mathjax and loaded from there: the pages render their math
    # offline (sphinx.ext.mathjax alone points at a CDN)
    "sphinx-mathjax-offline",
    "sphinx.ext.intersphinx",
    "sphinxarg.ext",
    "run_code",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_generated/**/*.md", "**/.ipynb_checkpoints"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
autosummary_generate = False

intersphinx_mapping = {}  # offline builds: no inventories fetched

html_theme = "furo"
html_title = f"neurospike {release}"
html_static_path = []
