"""``sklearn-mls info MODEL``: what a model file holds (read without unpickling)."""

from __future__ import annotations

import json

from .._persist import ModelFileError, _incompatibilities, read_model_header
from . import CLIError


def add_parser(sub):
    p = sub.add_parser(
        "info",
        help="show what a model file holds (versions, classes, pipeline)",
        description=(
            "Print a model file's header: the package and dependency versions it "
            "was saved with, its pipeline steps and classes, and whether this "
            "installation can load it. Nothing is unpickled."
        ),
    )
    p.add_argument("model", help="a model file written by 'sklearn-mls train'")
    p.add_argument("--json", action="store_true", help="print the raw JSON header")
    p.set_defaults(func=run)
    return p


def run(args):
    try:
        header = read_model_header(args.model)
    except FileNotFoundError:
        raise CLIError(f"no such model file: {args.model}") from None
    except ModelFileError as exc:
        raise CLIError(str(exc)) from None
    if args.json:
        print(json.dumps(header, indent=2))
        return 0
    print(f"model file: {args.model}")
    print(f"created:    {header.get('created')}")
    print(f"estimator:  {header.get('estimator')}")
    if header.get("steps"):
        print(f"steps:      {' -> '.join(header['steps'])}")
    if header.get("classes"):
        print(f"classes:    {', '.join(header['classes'])}")
    versions = header.get("versions", {})
    print("versions:   " + ", ".join(f"{k} {v}" for k, v in versions.items() if v))
    for key, value in (header.get("metadata") or {}).items():
        print(f"{key + ':':<11} {value}")
    problems = _incompatibilities(versions)
    if problems:
        print("loadable:   no - saved with " + ", ".join(problems))
        return 1
    print("loadable:   yes")
    return 0
