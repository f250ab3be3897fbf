"""Sphinx configuration of the Saurian in Drake documentation.

Built in CI with warnings as errors (`.ci/run`):

    python -m sphinx -W --keep-going -b html docs .ci/docs-build

The pages are Markdown (myst-parser); the API reference is autodoc on the
package's public API (`saurian_drake.__all__`), which imports pydrake.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's package, whatever is installed

project = "Saurian in Drake"
author = "the saurian_drake authors"
copyright = "the saurian_drake authors, BSD-3-Clause"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
# results/report.html is the report's own page for a browser, not a source;
# generated/ holds fragments that pages include (`saurian bench --markdown`).
exclude_patterns = ["_build", "results/*.html", "generated/*"]

myst_enable_extensions = ["dollarmath", "colon_fence"]
# Headings get anchors down to level 3, so pages can link to sections.
myst_heading_anchors = 3

# The API reference: every name of __all__, in its source order; no
# inherited members (the Drake base classes document those).
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "description"
# Type hints name pydrake's C++-bound classes and numpy arrays, whose
# targets this documentation cannot resolve; they are shown as text.
nitpicky = False

html_theme = "alabaster"
html_title = "Saurian in Drake"


# ---- docstrings written for pydrake's conventions ------------------------------
# The package's docstrings are reST read by autodoc; two of their habits need
# a word to Sphinx (configuration here, no warning suppressed):
#
# - A system's docstring lists its ports in a `.. pydrake_system::` block,
#   the directive of Drake's own documentation build (style: "Docstrings
#   that show the system"). Sphinx does not know it; `PydrakeSystem` shows
#   the block as written (name, input and output ports with units) as a
#   literal block under a "Ports" heading.
# - Docstrings write a magnitude as |λ| or |u|, which reST reads as a
#   substitution reference ("Undefined substitution referenced").
#   `escape_magnitudes` escapes such bars outside inline literals before the
#   docstring is parsed, so the page shows |λ| as written.

import re  # noqa: E402

from docutils import nodes  # noqa: E402
from docutils.parsers.rst import Directive  # noqa: E402


class PydrakeSystem(Directive):
    """`.. pydrake_system::` shown as its text."""

    has_content = True

    def run(self):
        text = "\n".join(self.content)
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [nodes.rubric(text="Ports"), block]


_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")
_MAGNITUDE = re.compile(r"(?<![\\\w|])\|(?=\S)([^|`]*?\S)\|(?![\w|])")


def escape_magnitudes(app, what, name, obj, options, lines):
    """Escapes |x| outside inline literals, in place (autodoc's event)."""
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        parts[::2] = [_MAGNITUDE.sub(r"\\|\1\\|", part) for part in parts[::2]]
        lines[i] = "".join(parts)


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    app.connect("autodoc-process-docstring", escape_magnitudes)
