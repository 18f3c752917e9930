"""Sphinx configuration of the ssao-ref manual.

Build locally (from the repository's root, after ``pip install -e '.[docs]'``)::

    sphinx-build -W --keep-going -n -b html docs docs/_build/html

Warnings are errors (``-W``) and cross-references are nitpicky (``-n``): a broken reference, a
public name without a docstring, an undocumented parameter or a failing notebook cell fails the
build. What is left out of those checks, and why, is said next to each setting below.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE))

from docstring_exclusions import NUMPYDOC_EXCLUDE  # noqa: E402

import ssao_ref  # noqa: E402  (after the path set-up above)

project = "ssao-ref"
author = "the ssao-ref authors"
copyright = "the ssao-ref authors, MIT licence"  # noqa: A001 (Sphinx's name)
release = version = ssao_ref.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "sphinx_copybutton",
    "ssao_docs",
]

# --- sources ----------------------------------------------------------------------------------
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "jupyter_execute", "docstring_exclusions.py",
                    "**.ipynb_checkpoints"]
templates_path = ["_templates"]
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3

# --- the notebooks: executed at every build, in a temporary folder, with their outputs shown --
# CI sets CI=true: the notebooks then run at their small size (SSAO_REF_NOTEBOOK_SIZE=small).
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    os.environ.setdefault("SSAO_REF_NOTEBOOK_SIZE", "small")
nb_execution_mode = "force"
nb_execution_in_temp = True
nb_execution_timeout = 900  # s per cell; the slowest cell takes ~15 s on a 2-core machine
nb_execution_raise_on_error = True  # a failing cell fails the build
nb_execution_show_tb = True

# --- API pages --------------------------------------------------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = False  # each module page lists exactly its __all__
autodoc_default_options = {"member-order": "bysource"}
# Signatures show parameter names and defaults; the types live in the numpydoc Parameters
# sections. Annotations in signatures would name numpy, trimesh and typing objects that cannot
# be cross-referenced without the network (intersphinx is unreachable from CI).
autodoc_typehints = "none"
numpydoc_show_class_members = False  # the class template lists members (no duplicate tables)
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False  # parameter types are prose ("(H, W) float32"), not references
numpydoc_attributes_as_param_list = True
# Checked on every documented object (each failure is a warning, hence an error):
#   GL08 the object has no docstring; PR01 a parameter is not documented; PR02 a documented
#   parameter does not exist; PR07 a parameter has no description; RT03 a Returns entry has no
#   description; SS01 there is no summary line.
# Not checked: the style checks (summary punctuation and capitalisation, section order, "See
# Also" descriptions), which this project's docstrings do not follow and which say nothing of
# whether the API is documented.
numpydoc_validation_checks = {"GL08", "PR01", "PR02", "PR07", "RT03", "SS01"}
# Objects whose docstrings still lack a section the checks ask for; each is listed in
# docs/docstring_exclusions.py with the fix it needs. The list only shrinks: a new object with
# the same gap fails the build.
numpydoc_validation_exclude = NUMPYDOC_EXCLUDE

# --- cross-references -------------------------------------------------------------------------
nitpicky = True
# Names of other projects: their inventories (intersphinx) are not reachable from CI, so a
# reference to numpy, scipy, trimesh, embreex, the standard library's modules or typing cannot
# resolve; these, and only these, are not reported.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|trimesh|embreex|moderngl|matplotlib|imageio|tifffile|OpenEXR"
               r"|hypothesis|pathlib|collections|typing|dataclasses|os|argparse|enum|abc"
               r"|concurrent|types|io|numbers|threading|_thread|tomllib)(\..*)?"),
    (r"py:.*", r"(ndarray|ArrayLike|NDArray|Path|PathLike|Trimesh|Callable|Iterable|Sequence"
               r"|Mapping|Iterator|Any|Enum|Warning|UserWarning|RuntimeWarning)"),
]

# --- HTML -------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = "ssao-ref"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_last_updated_fmt = None
