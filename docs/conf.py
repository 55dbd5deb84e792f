"""Sphinx configuration: the documentation site of servo-uio (docs/*.md through myst-parser,
the Python API through autodoc + napoleon, the CLI through sphinx-click, the C++ headers through
doxygen XML + breathe; diagrams through Graphviz, maths through a local MathJax, the furo theme).
The built site loads nothing from outside (tests/test_docs_offline.py).

Build (warnings are errors): ``pip install -e ".[docs]"`` then
``sphinx-build -W --keep-going -b html docs docs/_build/html``. Doxygen and Graphviz's ``dot``
must be on the PATH (``apt-get install doxygen graphviz``).
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

project = "servo-uio"
author = "servo-uio contributors"
copyright = "servo-uio contributors, Apache License 2.0"

try:
    from importlib.metadata import version as _version

    release = _version("servo-uio")
except Exception:  # pragma: no cover - building from a tree without the package installed
    release = "0.0"
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into _static/mathjax: no CDN (the C++ reference's formulas)
    "sphinx_click",
    "breathe",
    "sphinx.ext.graphviz",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "scripts", "Doxyfile"]

# Markdown: $...$ maths, anchors for the headings (cross-page links to a section)
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# autodoc: numpydoc-style docstrings through napoleon; members in source order
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "description"
napoleon_google_docstring = False
napoleon_numpy_docstring = True

# C++: doxygen XML of cpp/include/servo_uio, generated here at every build
DOXYGEN_OUT = HERE / "_build" / "doxygen"
breathe_projects = {"servo_uio": str(DOXYGEN_OUT / "xml")}
breathe_default_project = "servo_uio"
breathe_domain_by_extension = {"hpp": "cpp"}


def _run_doxygen() -> None:
    doxygen = shutil.which("doxygen")
    if doxygen is None:
        raise RuntimeError("doxygen not found: install it (apt-get install doxygen) to build the C++ reference")
    DOXYGEN_OUT.mkdir(parents=True, exist_ok=True)
    config = (HERE / "Doxyfile").read_text(encoding="utf-8") + f"\nOUTPUT_DIRECTORY = {DOXYGEN_OUT}\n"
    subprocess.run([doxygen, "-"], input=config.encode(), cwd=HERE, check=True)


_run_doxygen()

# Diagrams: ```{graphviz} blocks, rendered by Graphviz's dot at build time (apt-get install
# graphviz) into SVG files of the site: the pages load nothing from outside.
graphviz_output_format = "svg"
mathjax_path = "mathjax/tex-chtml.js"  # the copy of sphinx-mathjax-offline, in _static
graphviz_dot_args = ["-Gbgcolor=transparent"]

html_theme = "furo"
html_static_path: list[str] = []
html_title = "servo-uio"
nitpicky = False
napoleon_use_ivar = True  # "Attributes" as fields: dataclass fields are documented once, by autodoc


# The CLI's help texts are plain text (click prints them): |F| and a bare * would be read as
# reStructuredText substitutions and emphasis. Escape them, leaving sphinx-click's own
# line-block markers ("| " at the start of a line, for click's \b paragraphs) alone.
def _escape_help(app, ctx, lines):
    for i, line in enumerate(lines):
        stripped = line.lstrip(" ")
        indent = line[: len(line) - len(stripped)]
        lead = ""
        if stripped.startswith("| ") or stripped == "|":
            lead, stripped = stripped[:2], stripped[2:]
        lines[i] = indent + lead + stripped.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*")


def setup(app):
    for event in ("description", "epilog", "options", "arguments"):
        app.connect(f"sphinx-click-process-{event}", _escape_help)
