"""Safe output files: written beside their final path, moved in when complete.

Every file the package writes for a user (LAS/LAZ scans, CSV tables, model
files, segment folders) goes through :class:`OutputGroup`: each output is first
written to a temporary path in the same folder, named
``.<name>.mls-partial-<pid>-<token><suffix>`` so that it keeps its suffix (laspy
chooses LAZ compression by it) and is recognisable. When every output of the
group is complete they are moved into place with :func:`os.replace`, one after
the other; when anything fails, the temporaries are removed and earlier files
at the final paths are untouched. A run killed with ``kill -9`` leaves only
temporaries behind, which :func:`remove_stale_partials` (called by every new
group for its folders) deletes when the process that made them is gone; the
same holds for the work folders of :meth:`OutputGroup.scratch`.

:func:`check_outputs` refuses an output that is one of the inputs (same file by
:func:`os.path.samefile` or by resolved path) or that names one output twice.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
from pathlib import Path

__all__ = [
    "OutputGroup",
    "SameFileError",
    "check_outputs",
    "commit_or_abort",
    "final_name",
    "is_special",
    "partial_name",
    "refuse_special",
    "remove_stale_partials",
    "temporary_for",
]

_MARK = ".mls-partial-"
_PARTIAL_RE = re.compile(r"^\.(?P<name>.+)\.mls-partial-(?P<pid>\d+)-[0-9a-f]+")
# an earlier folder moved aside while a new one takes its place
_ASIDE = ".mls-aside-"
_ASIDE_RE = re.compile(r"^\.(?P<name>.+)\.mls-aside-(?P<pid>\d+)-[0-9a-f]+$")


class SameFileError(ValueError):
    """An output path is an input, or two outputs are the same path."""


def _same(a, b):
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists() and os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return a.resolve() == b.resolve()


def check_outputs(outputs, inputs=None):
    """Refuse outputs that are inputs, or that repeat one another.

    Parameters
    ----------
    outputs : dict of {str: path-like}
        Output kind (used in the message, e.g. ``"--output"``) -> path.
        ``None`` paths are skipped.
    inputs : dict of {str: path-like}, default=None
        Input kind -> path. A folder input also protects every file in it.

    Raises
    ------
    SameFileError
        Naming the two arguments and the path.

    Examples
    --------
    >>> check_outputs({"-o": "out.las"}, {"SCAN": "in.las"})
    >>> check_outputs({"-o": "in.las"}, {"SCAN": "in.las"})
    Traceback (most recent call last):
    ...
    sklearn_mls.utils._atomic.SameFileError: -o in.las is the input SCAN; ...
    """
    outs = [(k, Path(v)) for k, v in outputs.items() if v is not None]
    ins = [(k, Path(v)) for k, v in (inputs or {}).items() if v is not None]
    for i, (ko, po) in enumerate(outs):
        for ki, pi in ins:
            inside = pi.is_dir() and _is_within(po, pi)
            holds = po.is_dir() and _is_within(pi, po)
            if _same(po, pi) or inside or holds:
                where = "the input"
                if not _same(po, pi):
                    where = (
                        "inside the input" if inside else "a folder holding the input"
                    )
                raise SameFileError(
                    f"{ko} {po} is {where} {ki}; refusing to overwrite an input "
                    "(choose another output path)"
                )
        for kj, pj in outs[i + 1 :]:
            if _same(po, pj):
                raise SameFileError(
                    f"{ko} and {kj} are the same path {po}; choose two paths"
                )


def _is_within(path, folder):
    try:
        Path(path).resolve().relative_to(Path(folder).resolve())
    except ValueError:
        return False
    return True


def partial_name(path):
    """The temporary path beside ``path`` that an output is written to first.

    Examples
    --------
    >>> p = partial_name("out/scan.laz")
    >>> p.parent.name, p.name.startswith(".scan.laz.mls-partial-"), p.suffix
    ('out', True, '.laz')
    """
    path = Path(path)
    token = secrets.token_hex(4)
    return path.with_name(f".{path.name}{_MARK}{os.getpid()}-{token}{path.suffix}")


def temporary_for(path):
    """The file a writer of ``path`` writes first: a new temporary beside it
    (:func:`partial_name`), or ``path`` itself when it is one already (the
    temporary of an :class:`OutputGroup`, moved into place by the group).

    Examples
    --------
    >>> temporary_for("out/scan.laz").name.startswith(".scan.laz.mls-partial-")
    True
    >>> p = partial_name("out/scan.laz")
    >>> temporary_for(p) == p
    True
    """
    path = Path(path)
    if final_name(path) != path:
        return path
    refuse_special(path)
    return partial_name(path)


def is_special(path):
    """Whether ``path`` exists and is neither a file nor a folder (a pipe,
    device or socket)."""
    path = Path(path)
    return path.exists() and not (path.is_file() or path.is_dir())


def refuse_special(path):
    """Refuse to write over a pipe, device or socket.

    Moving a finished file onto such a path would replace that node
    (``/dev/null`` too); a missing path, a file or a folder passes.

    Parameters
    ----------
    path : str or path-like

    Raises
    ------
    ValueError
        Naming the path.
    """
    if is_special(path):
        raise ValueError(
            f"{path} is not a regular file (a pipe, device or socket); refusing "
            "to replace it"
        )


def final_name(path):
    """The final path a temporary from :func:`partial_name` stands for
    (other paths unchanged), for messages that name the user's file.

    Examples
    --------
    >>> str(final_name(partial_name("out/scan.laz")))
    'out/scan.laz'
    >>> str(final_name("out/scan.laz"))
    'out/scan.laz'
    """
    path = Path(path)
    m = _PARTIAL_RE.match(path.name)
    return path if m is None else path.with_name(m.group("name"))


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(folder):
    """Delete temporaries left in ``folder`` by runs that were killed.

    Only names made by :func:`partial_name` whose process no longer runs are
    removed. An earlier output folder that a killed run had moved aside to
    put its new one in place is moved back when its place is empty (and
    removed when the new one is in). Returns the removed paths.
    """
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for entry in sorted(folder.iterdir()):
        aside = _ASIDE_RE.match(entry.name)
        if aside is not None and not _alive(int(aside.group("pid"))):
            # killed between moving an earlier folder aside and moving the
            # new one in: the earlier folder goes back unless a new one is in
            final = folder / aside.group("name")
            if not final.exists():
                os.replace(entry, final)
                continue
        m = aside or _PARTIAL_RE.match(entry.name)
        if m is None or _alive(int(m.group("pid"))):
            continue
        _remove(entry)
        removed.append(entry)
    return removed


def _remove(path):
    path = Path(path)
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        pass


def commit_or_abort(exc_type, commit, abort):
    """Leave a ``with`` block: ``commit()`` when it succeeded, else ``abort()``.

    The ``__exit__`` of an output that is either completed or removed: a
    ``commit`` that fails is followed by ``abort`` and its exception goes on.

    Parameters
    ----------
    exc_type : type or None
        The ``__exit__`` argument: the exception's type, None on success.
    commit, abort : callable
        Called without arguments.

    Returns
    -------
    False
        The block's exception, if any, is not suppressed.
    """
    if exc_type is None:
        try:
            commit()
        except BaseException:
            abort()
            raise
    else:
        abort()
    return False


class OutputGroup:
    """Outputs that appear together, complete, or not at all.

    Use as a context manager: :meth:`path` gives the temporary path to write
    each output to; on a clean exit every temporary is moved to its final
    path, on an exception every temporary is removed and the final paths keep
    what they had.

    Parameters
    ----------
    inputs : dict of {str: path-like}, default=None
        Inputs the outputs must not be (checked by :meth:`path`).

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> final = os.path.join(d, "table.csv")
    >>> with OutputGroup() as out:
    ...     with open(out.path(final), "w") as fh:
    ...         _ = fh.write("a,b\\n")
    >>> open(final).read()
    'a,b\\n'
    >>> sorted(os.listdir(d))
    ['table.csv']
    """

    def __init__(self, inputs=None):
        self.inputs = dict(inputs or {})
        self._pending = []  # (temporary, final)
        self._scratch = []  # work folders removed at the end either way
        self._made = []  # folders this group created, removed on abort if empty

    def _folder(self, folder):
        """Create ``folder`` (and missing parents), then clean its stale
        temporaries."""
        folder = Path(folder)
        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        folder.mkdir(parents=True, exist_ok=True)
        self._made.extend(reversed(missing))
        remove_stale_partials(folder)

    def path(self, final, *, kind="output", folder=False):
        """A temporary path for ``final`` (created as a folder if ``folder``).

        The folder that will hold ``final`` is created if missing, and stale
        temporaries in it are removed.
        """
        final = Path(final)
        check_outputs(
            {kind: final, **{f"output {f}": f for _, f in self._pending}},
            self.inputs,
        )
        refuse_special(final)
        self._folder(final.parent)
        tmp = partial_name(final)
        if folder:
            tmp.mkdir()
        self._pending.append((tmp, final))
        return tmp

    def scratch(self, folder):
        """A new work folder inside ``folder``, removed when the group ends.

        It is named as a temporary, so the one of a killed run is cleaned by
        the next group that writes into ``folder``.
        """
        self._folder(folder)
        tmp = partial_name(Path(folder) / "work")
        tmp.mkdir()
        self._scratch.append(tmp)
        return tmp

    def _clear_scratch(self):
        for tmp in self._scratch:
            _remove(tmp)
        self._scratch = []

    def commit(self):
        """Move every temporary to its final path."""
        for tmp, final in self._pending:
            if tmp.is_dir() and final.is_dir():
                # a folder replaces an earlier folder: move the old one aside
                # first, so a failure in between leaves one of the two whole
                old = final.with_name(
                    f".{final.name}{_ASIDE}{os.getpid()}-{secrets.token_hex(4)}"
                )
                os.replace(final, old)
                os.replace(tmp, final)
                _remove(old)
            else:
                os.replace(tmp, final)
        self._pending = []
        self._made = []
        self._clear_scratch()

    def abort(self):
        """Remove every temporary; final paths are untouched.

        Folders the group created for its outputs are removed again when they
        are empty.
        """
        for tmp, _ in self._pending:
            _remove(tmp)
        self._pending = []
        self._clear_scratch()
        for folder in reversed(self._made):
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._made = []

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        return commit_or_abort(exc_type, self.commit, self.abort)
