"""Sphinx configuration of poroframe's documentation site (``make docs``; MyST Markdown sources).

Pages generated at build time from the code, so that they cannot drift from it (``_ext/generate.py``):
the scenario key reference (``poroframe schema``), the model equations of every registered phase
(each phase module's docstring) and the literate examples of ``examples/`` (jupytext percent format).
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "poroframe"
author = "the poroframe developers"
copyright = "the poroframe developers (MIT); data CC0"
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "generate"]
source_suffix = {".md": "markdown"}
master_doc = "index"
exclude_patterns = ["_build", "figures/*.csv"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
html_theme = "alabaster"
html_static_path = []
html_title = "poroframe"
autodoc_member_order = "bysource"
autodoc_typehints = "description"
nitpicky = False
