"""Sphinx configuration: the guide pages (markdown, through myst-parser) and an API reference
generated from the numpydoc docstrings (autodoc + autosummary + numpydoc).

Build (warnings are errors; nothing is downloaded: no intersphinx):
    python3 -m sphinx -W --keep-going -b html docs docs/_build/html
"""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

project = "mtlmilp"
author = "the mtlmilp developers"
copyright = "2026, the mtlmilp developers"  # noqa: A001 - Sphinx's name

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_templates", "api/generated/*.rst.tmp"]
templates_path = ["_templates"]

# markdown: GitHub-style heading anchors, so the README's and the guide's `page.md#heading` links resolve
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
suppress_warnings = ["myst.header"]  # the generated benchmark tables start at '###' under the page's '#'

# API reference: one page per module, members documented where they are defined (not re-exported)
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
# optional extras are mocked, so the site builds with the docs extra alone
autodoc_mock_imports = ["gurobipy", "starlette", "uvicorn", "dask", "distributed", "stlpy", "websockets"]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = "mtlmilp"
html_static_path: list[str] = []
