"""Sphinx configuration of the mckibben documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html``.
``MCKIBBEN_DOCS_FAST=1`` skips running the gallery's examples and the
reproduction behind the "paper vs ours" page (the pages are still built).
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import mckibben  # noqa: E402

FAST = os.environ.get("MCKIBBEN_DOCS_FAST", "") not in ("", "0")

project = "mckibben"
author = "the mckibben authors"
copyright = author  # the footer read "Copyright ©" with nothing after it
release = mckibben.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "mckibben_docs",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "gallery/*.py", "gallery/*.ipynb"]
html_theme = "furo"
html_title = f"mckibben {release}"
html_static_path = ["_static"]
html_css_files = ["mckibben.css"]

# API reference: pages generated from the code (see _ext/mckibben_docs.py).
autosummary_generate = True  # set to the API pages by _ext/mckibben_docs.py
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# Gallery: one page per script in examples/, with the figure it draws. The scripts of
# examples/optional/ need extra packages (torch, stable-baselines3): shown, never executed.
GALLERY_RUNS = r"^(?!.*[\\/]examples[\\/]optional[\\/])"
"""sphinx-gallery executes the scripts whose path this matches (re.search): all but examples/optional/."""
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "gallery",
    "filename_pattern": GALLERY_RUNS,
    "plot_gallery": "False" if FAST else "True",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "show_signature": False,
}

# "paper vs ours": the reproduction is run once into this cache.
mckibben_reproduce_cache = str(HERE / "_build" / "reproduce-cache")
mckibben_reproduce = not FAST
