"""Sphinx configuration of the sklearn_mls documentation."""

import os
import re
import sys
from pathlib import Path

import sklearn_mls

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "docs"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "sklearn_mls"
author = "sklearn_mls developers"
copyright = "2026, sklearn_mls developers"
version = release = sklearn_mls.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
templates_path = ["_templates"]
exclude_patterns = [
    "_build",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.md5",
]
html_theme = "pydata_sphinx_theme"
html_theme_options = {"navigation_with_keys": False}
html_static_path = []

# scikit-learn's generated ``set_{method}_request`` methods document sklearn's
# own glossary; they are the same on every estimator (see "Metadata routing"
# in the user guide), so the API pages leave them out.
_SKIP_MEMBER = re.compile(r"^set_\w+_request$")


def _skip_member(app, what, name, obj, skip, options):
    if _SKIP_MEMBER.match(name):
        return True
    return skip


def setup(app):
    app.connect("autodoc-skip-member", _skip_member)


sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "reset_argv": "_gallery.reset_argv",  # docs/_gallery.py
    "matplotlib_animations": False,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
}
