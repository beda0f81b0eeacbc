"""Files in and out of the command line: inputs that can be read, outputs that
lose nothing.

An input must be a file or a folder (a pipe would block the read, a device
never ends), and a ``.laz`` one needs a LAZ codec. Outputs are checked
before any work against every input and each other (same file, same
resolved path, inside an input folder), may not replace a pipe or device,
a folder by a file or the reverse, another program's LAS/LAZ scan or a
non-model file by a model; they are written to temporaries and moved into
place together (:class:`~sklearn_mls.utils._atomic.OutputGroup`), and a
write error names the option and the path the user gave.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

from ..utils._atomic import is_special
from . import CLIError

__all__ = [
    "check_output_args",
    "laz_codec",
    "output_files",
    "regular_input",
    "replaceable_file",
    "replaceable_folder",
]


def regular_input(path):
    """Refuse an input that exists but is neither a file nor a folder (a
    pipe would block the read forever, a device never ends)."""
    path = Path(path)
    if is_special(path):
        raise CLIError(
            f"{path} is not a regular file (a pipe, device or socket); name a file"
        )
    return path


def laz_codec(path, kind=None, *, write=False):
    """Refuse a ``.laz`` input or output when no LAZ codec is installed,
    before any work."""
    from ..datasets._las_layout import check_laz_backend

    try:
        check_laz_backend(path, write=write)
    except ImportError as exc:
        raise CLIError(f"{kind + ' ' if kind else ''}{exc}") from None


def _writable_folder(path, kind):
    """Refuse an output whose folder (its nearest existing one) cannot be
    written, before the work."""
    folder = Path(os.path.abspath(path)).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise CLIError(f"{kind} {path}: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CLIError(f"{kind} {path}: cannot write into the folder {folder}")


def check_output_args(outputs, inputs=None, *, folders=(), models=()):
    """The checks :func:`output_files` makes before any work.

    For a command that wants them before a long computation (it calls
    :func:`output_files` when the outputs are ready, which checks again).

    Parameters
    ----------
    outputs, inputs, folders, models
        As for :func:`output_files`.

    Returns
    -------
    outputs, inputs : dict of {str: Path}
        ``None`` paths dropped.

    Raises
    ------
    CLIError
        For an output that is an input or repeats another, names no file
        (``.``), is a pipe or device, needs a LAZ codec that is missing, lies
        in a folder that cannot be written, or would replace a folder, a
        file of another kind or another program's scan.
    """
    from ..utils._atomic import SameFileError, check_outputs

    outputs = {k: Path(v) for k, v in outputs.items() if v is not None}
    inputs = {k: Path(v) for k, v in (inputs or {}).items() if v is not None}
    try:
        check_outputs(outputs, inputs)
    except SameFileError as exc:
        raise CLIError(str(exc)) from None
    for kind, path in outputs.items():
        if path.name in ("", ".", ".."):
            what = "a new folder" if kind in folders else "a file"
            raise CLIError(f"{kind} {path}: name {what}, not {str(path)!r}")
        if is_special(path):
            raise CLIError(
                f"{kind} {path} is not a regular file (a pipe, device or socket); "
                "name a file"
            )
        laz_codec(path, kind, write=True)
        _writable_folder(path, kind)
        if kind in folders and path.exists() and not path.is_dir():
            raise CLIError(f"{kind} {path} is a file; the output is a folder")
        if kind not in folders and path.is_dir():
            raise CLIError(f"{kind} {path} is a folder; name the output file")
        if kind not in folders:
            replaceable_file(path, kind, model=kind in models)
    return outputs, inputs


@contextmanager
def output_files(outputs, inputs=None, *, folders=(), models=()):
    """Temporary paths for a command's outputs, moved into place together.

    Before any work, every output is checked against every input and the
    other outputs (:func:`~sklearn_mls.utils._atomic.check_outputs`: same
    file, same resolved path, or inside an input folder), a file output may
    not be an existing folder nor a folder output an existing file, and
    missing output folders are created. The block writes each output to the
    temporary path yielded for it (a dict, same keys as ``outputs``); on a
    clean exit all are moved to their final paths, on an error none is and
    the temporaries are removed (:class:`~sklearn_mls.utils._atomic.OutputGroup`).

    Parameters
    ----------
    outputs : dict of {str: path-like}
        Argument name (used in messages, e.g. ``"-o"``) -> final path;
        ``None`` paths are skipped.
    inputs : dict of {str: path-like}, default=None
        Argument name -> input file or folder; ``None`` paths are skipped.
    folders : sequence of str
        Keys of ``outputs`` that are folders.
    models : sequence of str
        Keys of ``outputs`` that are model files (an existing file there
        must be a model file, :func:`replaceable_file`).

    Raises
    ------
    CLIError
        For a refused output, or an ``OSError`` while creating, writing or
        moving the outputs (e.g. a full disk).
    """
    from ..utils._atomic import OutputGroup

    outputs, inputs = check_output_args(outputs, inputs, folders=folders, models=models)
    try:
        with OutputGroup(inputs) as group:
            yield {
                kind: group.path(path, kind=kind, folder=kind in folders)
                for kind, path in outputs.items()
            }
    except BrokenPipeError:
        raise  # standard output closed (``| head``): not an output file's fault
    except OSError as exc:
        raise CLIError(_output_error(exc, outputs)) from None


def _output_error(exc, outputs):
    """One line for an ``OSError`` while writing: the option and the path the
    user gave (not the hidden temporary written first)."""
    from ..utils._atomic import final_name

    name = getattr(exc, "filename", None)
    reason = exc.strerror or str(exc)
    if name is None:
        paths = ", ".join(f"{k} {p}" for k, p in outputs.items())
        return f"cannot write {paths}: {reason}"
    # every temporary on the way to the user's name: a file inside a
    # folder output is written under the folder's temporary
    parts = Path(os.fsdecode(name)).parts
    final = Path(*(final_name(Path(p)).name or p for p in parts))
    for kind, path in outputs.items():
        if final == path or path in final.parents or final in path.parents:
            return f"cannot write {kind} {path}: {reason}"
    return f"cannot write {final}: {reason}"


def replaceable_file(path, kind, *, model=False):
    """Refuse to replace an existing file that this package did not write.

    A LAS/LAZ output may replace a scan written by sklearn_mls (its header's
    generating software), not another (a survey named by mistake); a model
    output may replace a model file only. Other files (tables) are
    replaced.
    """
    path = Path(path)
    if not path.is_file():
        return
    keep = "refusing to replace it (choose a new name, or remove it first)"
    if model:
        from .._persist import MAGIC

        try:
            with open(path, "rb") as fh:
                magic = fh.read(len(MAGIC))
        except OSError as exc:
            raise CLIError(
                f"{kind} {path} exists and cannot be read to check that it is a "
                f"model file ({exc.strerror or exc}); {keep}"
            ) from None
        if magic != MAGIC:
            raise CLIError(f"{kind} {path} exists and is not a model file; {keep}")
        return
    if path.suffix.lower() not in (".las", ".laz"):
        return
    try:
        import laspy

        from ..datasets._las_layout import check_las_records

        check_las_records(path)
        with laspy.open(path) as reader:
            software = reader.header.generating_software.strip("\0 ")
    except Exception:  # noqa: BLE001 - any unreadable file is not ours
        software = None
    if software != "sklearn_mls":
        what = f"written by {software!r}" if software else "not a LAS/LAZ scan"
        raise CLIError(
            f"{kind} {path} exists and is a file sklearn-mls did not write "
            f"({what}); {keep}"
        )


def replaceable_folder(folder, kind, owned):
    """Refuse to replace an existing ``folder`` that holds foreign entries.

    A folder output is replaced whole, so it may only hold what the command
    itself writes there: ``owned(entry)`` says whether a
    :class:`~pathlib.Path` inside the folder is one of those.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    foreign = sorted(e.name for e in folder.iterdir() if not owned(e))
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise CLIError(
            f"{kind} {folder} holds files this command does not write ({shown}) "
            "and would be replaced whole; choose a new or empty folder"
        )
