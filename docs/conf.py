"""Sphinx configuration: the docs pages (MyST Markdown) and the API reference from the numpydoc docstrings.

Build (the test command does it with warnings as errors)::

    python -m sphinx -W --keep-going -b html docs build/docs

It documents the *installed* ``qcdos`` package (``pip install ".[docs]"``).
"""

import qcdos

project = "qcdos"
author = "qcdos developers"
release = qcdos.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "numpydoc",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "figures/*.md"]

# Headings get GitHub-style anchors, so links such as theory.md#section-iv-computed-vs-printed
# work on GitHub, in the report and here alike.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False  # autodoc's :members: lists them once
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

html_theme = "alabaster"
html_title = f"qcdos {release}"


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write |x| for absolute values and norms, as the paper does; reST would read
    |x| as a substitution reference. Escape the bars outside inline literals (``...``)."""
    for i, line in enumerate(lines):
        parts = line.split("``")
        for j in range(0, len(parts), 2):  # even parts lie outside ``literals``
            parts[j] = parts[j].replace("|", r"\|")
        lines[i] = "``".join(parts)


def setup(app):
    # numpydoc parses at priority 500 (default); escape first.
    app.connect("autodoc-process-docstring", _escape_bars, priority=100)
