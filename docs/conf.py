"""Sphinx configuration of the sb3_robust documentation (MyST markdown pages, furo theme)."""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The package is normally installed (editable); this makes a plain checkout build too.
sys.path.insert(0, str(ROOT))
# Plots in docstrings/examples never need a display.
os.environ.setdefault("MPLBACKEND", "Agg")

# The "Results" tables are generated from benchmarks/results/ at every build (docs/results/, included by the pages).
sys.path.insert(0, str(Path(__file__).resolve().parent))
import results_tables  # noqa: E402

results_tables.write_all()

project = "sb3_robust"
author = "sb3_robust contributors"
copyright = "sb3_robust contributors"
release = (ROOT / "sb3_robust" / "version.txt").read_text().strip()
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    # MathJax bundled into _static/: formulas render offline (Sphinx's default loads it from a CDN).
    "sphinx-mathjax-offline",
]
# No intersphinx: the build must work without network access.

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# results/: generated tables, included by the algorithm pages, not pages of their own.
exclude_patterns = ["_build", "results", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"show-inheritance": True}

html_theme = "furo"
html_title = f"sb3_robust {release}"
