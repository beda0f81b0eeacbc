"""``sklearn-mls convert OLD -o NEW --trust-pickle``: rewrite an old model file.

Model files of the first format hold a pickle, which runs code stored in it
when loaded; they are refused everywhere else. This command unpickles one —
only with ``--trust-pickle``, the user's statement that the file comes from a
trusted source — and saves the model in the current format, which holds no
code.
"""

from __future__ import annotations

from .._persist import (
    FORMAT_VERSION,
    PICKLE_FORMAT_VERSION,
    ModelFileError,
    _load_pickle_model,
    read_model_header,
    save_model,
)
from . import CLIError
from ._common import add_file_command
from ._files import check_output_args, regular_input


def add_parser(sub):
    p = add_file_command(
        sub,
        "convert",
        help="rewrite an old (pickle) model file in the current format",
        description=(
            "Convert a model file of the old pickle format to the current one, "
            "which holds no code. Unpickling runs code stored in the file: pass "
            "--trust-pickle only for a file from a source you trust (your own "
            "training runs). Re-training the model is the alternative."
        ),
    )
    p.add_argument("model", metavar="OLD", help="a model file of the pickle format")
    p.add_argument("-o", "--output", required=True, metavar="NEW", help="new file")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="unpickle OLD: it runs any code stored in it (trusted sources only)",
    )
    p.set_defaults(func=run)
    return p


def run(args):
    regular_input(args.model)
    check_output_args({"-o": args.output}, {"OLD": args.model}, models=("-o",))
    try:
        header = read_model_header(args.model)
    except FileNotFoundError:
        raise CLIError(f"no such model file: {args.model}") from None
    except (ModelFileError, OSError) as exc:
        raise CLIError(str(exc)) from None
    version = header["format_version"]
    if version != PICKLE_FORMAT_VERSION:
        print(
            f"{args.model} uses model format {version}, not the old pickle format "
            f"{PICKLE_FORMAT_VERSION}: nothing to convert"
            + (" (it loads as it is)." if version == FORMAT_VERSION else ".")
        )
        return 1
    if not args.trust_pickle:
        raise CLIError(
            f"{args.model} is a pickle: converting it runs any code stored in it. "
            "Pass --trust-pickle if you trust its source; otherwise re-train the "
            "model."
        )
    try:
        model, old = _load_pickle_model(args.model)
    except ModelFileError as exc:
        raise CLIError(str(exc)) from None
    metadata = dict(old["metadata"], converted_from=str(args.model))
    metadata.setdefault("created_as_pickle", old["created"])
    try:
        save_model(model, args.output, metadata=metadata)
    except (ModelFileError, ValueError, OSError) as exc:
        raise CLIError(f"cannot write {args.output}: {exc}") from None
    print(f"converted {args.model} (pickle) to {args.output} (format {FORMAT_VERSION})")
    return 0
