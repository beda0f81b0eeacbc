"""Helpers of the example gallery, importable by name from ``conf.py``."""

import tempfile

#: Where example scripts that take an output folder write their files during
#: the docs build (not into the source tree).
OUT_DIR = tempfile.mkdtemp(prefix="sklearn_mls_gallery_")


def reset_argv(gallery_conf, script_vars):
    """``sys.argv[1:]`` of each example script: the output folder."""
    return [OUT_DIR]
