"""The command line's shared behaviour (subcommands have their own tests)."""

import subprocess
import sys

import pytest

from sklearn_mls import __version__
from sklearn_mls._cli import build_parser, main


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "demo" in out and "usage" in out.lower()


def test_subcommands_are_discovered():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert "demo" in sub.choices


def test_python_dash_m_entry_point():
    out = subprocess.run(
        [sys.executable, "-m", "sklearn_mls", "--version"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0 and __version__ in out.stdout


def test_building_the_parser_imports_no_heavy_library():
    # every command builds the whole parser first: its help and choices must
    # come without scikit-learn, numba or laspy (each subcommand imports what
    # it runs)
    code = (
        "import sys; from sklearn_mls._cli import build_parser; build_parser(); "
        "print(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'sklearn', 'scipy', 'numba', 'laspy', 'skops', 'torch'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_unknown_subcommand_exits_2():
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2


def test_out_of_core_error_says_what_the_workers_must_see():
    from sklearn_mls._cli._common import out_of_core_error

    err = out_of_core_error(OSError("no such file"), "tcp://h:8786", "failed: ")
    assert str(err).startswith("failed: no such file (the workers of tcp://h:8786")
    assert "output folder at the same paths" in str(err)
    # no cluster: no hint; a missing dask.distributed: its own message alone
    assert str(out_of_core_error(OSError("x"), None, "failed: ")) == "failed: x"
    assert str(out_of_core_error(ImportError("pip install"), "a", "p: ")) == (
        "pip install"
    )
    assert str(out_of_core_error(ValueError("bad"), "a", "p: ")) == "p: bad"
