"""Sphinx configuration of the smcdesign documentation (``make docs``).

Built with warnings as errors (``sphinx-build -W --keep-going``). The API reference and the
command-line reference are generated from the code at build time (``_ext/smcdesign_docs.py``);
the notebooks of ``notebooks/`` (through the ``docs/notebooks`` symlink) are rendered as
committed, without executing them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

# Plots made while importing or documenting must never open a window.
os.environ.setdefault("MPLBACKEND", "Agg")

import smcdesign  # noqa: E402

project = "smcdesign"
author = "smcdesign developers"
copyright = "smcdesign developers"  # noqa: A001 -- the name Sphinx reads
release = smcdesign.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "smcdesign_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "Thumbs.db",
    ".DS_Store",
    # notebooks/README.md is included into study_notebooks.md, not a page of its own
    "notebooks/README.md",
    "**/.ipynb_checkpoints",
]

# -- autodoc / numpydoc -----------------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
# Signatures name the array aliases instead of spelling out numpy's unions.
autodoc_type_aliases = {
    "ArrayLike": "numpy.typing.ArrayLike",
    "NDArray": "numpy.typing.NDArray",
    "FloatArray": "numpy.ndarray",
}
# Methods and properties are documented by autodoc (:members:); numpydoc's own member
# tables would list them a second time.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- MyST / notebooks -------------------------------------------------------------------------
nb_execution_mode = "off"  # the notebooks are committed without outputs and not run here
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# -- warnings ---------------------------------------------------------------------------------
# Built with -W: every warning fails the build, and none is suppressed. Not nitpicky: a
# reference to an object that is not documented (a private helper, a numpy or CasADi type)
# renders as plain code instead of failing. Absolute values |x| in the docstrings are read
# as bars, not substitutions (smcdesign_docs.escape_absolute_values).
nitpicky = False
suppress_warnings: list[str] = []

# -- HTML -------------------------------------------------------------------------------------
html_theme = "alabaster"
html_title = f"smcdesign {release}"
html_static_path: list[str] = []
html_theme_options = {
    "description": "Friction identification, variable-gain sliding mode control, "
    "sampled-data simulation and C export",
    "fixed_sidebar": True,
}
