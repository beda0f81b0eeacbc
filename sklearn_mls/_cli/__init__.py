"""The ``sklearn-mls`` command line: files in, files out.

Each subcommand lives in its own module of this package and defines
``add_parser(subparsers)`` (which sets ``func`` on its parser) — a module added
here is picked up without editing this file.
"""

from __future__ import annotations

import argparse
import pkgutil
import sys
import warnings
from importlib import import_module

from .._version import __version__

__all__ = ["main", "run", "build_parser"]


class CLIError(Exception):
    """An error the user can act on: printed without a traceback, exit 2."""


def build_parser():
    parser = argparse.ArgumentParser(
        prog="sklearn-mls",
        description=(
            "Classify objects in mobile-lidar street scans (segment, train, "
            "predict, evaluate) with scikit-learn-compatible estimators."
        ),
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {__version__}"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = import_module(f"{__name__}.{info.name}")
        module.add_parser(sub)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    args = parser.parse_args(argv)
    # the words the command was given, as a user would type them again
    args.argv = argv
    if not getattr(args, "func", None):
        parser.print_help()
        return 0

    def one_line(message, category, filename, lineno, file=None, line=None):
        # a warning reads like the errors: one line, no source excerpt
        print(f"sklearn-mls {args.command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line
            return int(args.func(args) or 0)
    except CLIError as exc:
        print(f"sklearn-mls {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `sklearn-mls ... | head`: the reader left
        return BROKEN_PIPE


#: exit code of a command whose standard output was closed (128 + SIGPIPE)
BROKEN_PIPE = 141


def run():
    """The ``sklearn-mls`` program: :func:`main`, then exit with its code.

    After a closed standard output (``| head``), standard output is pointed
    at the null device before the interpreter's final flush, which would
    raise again; :func:`main` itself leaves the caller's descriptors alone.
    """
    code = main()
    if code == BROKEN_PIPE:  # pragma: no cover - needs a closed pipe
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    sys.exit(code)
