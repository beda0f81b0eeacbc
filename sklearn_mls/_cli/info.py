"""``sklearn-mls info MODEL``: what a model file holds (its header only)."""

from __future__ import annotations

import json

from .._persist import (
    FORMAT_VERSION,
    model_file_problem,
    plain_text,
    read_model_header,
)
from ._common import read_model_file


def add_parser(sub):
    p = sub.add_parser(
        "info",
        help="show what a model file holds (versions, classes, pipeline)",
        description=(
            "Print a model file's header: the package and dependency versions it "
            "was saved with, its pipeline steps and classes, and whether this "
            "installation can load it (by the checks 'predict' makes before it "
            "reads the model; the types the model names are checked when it is "
            "loaded). Only the header is read. Exit 1 when the file cannot be "
            "loaded here."
        ),
    )
    p.add_argument("model", help="a model file written by 'sklearn-mls train'")
    p.add_argument("--json", action="store_true", help="print the raw JSON header")
    p.set_defaults(func=run)
    return p


def _print(line):
    """Print a line built from header fields as one line of plain text:
    control characters (a terminal escape, a newline that would forge a
    line) and unencodable characters are shown escaped."""
    print(plain_text(line))


def _text(value):
    if isinstance(value, list):
        return ", ".join(str(v) for v in value)
    return str(value)


def run(args):
    header = read_model_file(read_model_header, args.model)
    problem = model_file_problem(header, path=args.model)
    if args.json:
        print(json.dumps(header, indent=2))
        return 1 if problem else 0
    _print(f"model file: {args.model}")
    _print(f"format:     {header['format_version']}")
    # a newer format's header is only checked for its version: print what fits
    for key, label in (("created", "created"), ("estimator", "estimator")):
        if isinstance(header.get(key), str):
            _print(f"{label + ':':<11} {header[key]}")
    if header.get("steps") and isinstance(header["steps"], list):
        _print(f"steps:      {' -> '.join(map(str, header['steps']))}")
    if header.get("classes") and isinstance(header["classes"], list):
        _print(f"classes:    {_text(header['classes'])}")
    versions = header.get("versions")
    if isinstance(versions, dict):
        _print("versions:   " + ", ".join(f"{k} {v}" for k, v in versions.items() if v))
    payload = header.get("payload")
    if isinstance(payload, dict) and header["format_version"] == FORMAT_VERSION:
        _print(
            f"payload:    estimator {payload['skops']:,} bytes (skops), network "
            f"weights {payload['torch']:,} bytes (torch tensors)"
        )
    metadata = header.get("metadata")
    for key, value in (metadata if isinstance(metadata, dict) else {}).items():
        _print(f"{key + ':':<11} {_text(value)}")
    if problem:
        _print(f"loadable:   no - {problem}")
        return 1
    _print("loadable:   yes (by its header; the types it holds are checked on load)")
    return 0
