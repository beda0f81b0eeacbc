"""numba's cache lives outside the package folder (sklearn_mls._jit)."""

import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest

import sklearn_mls
from sklearn_mls import _jit

REPO = Path(__file__).resolve().parents[1]

# compiles the ground-filter and connected-component kernels
_COMPILE = (
    "import numpy as np; "
    "from sklearn_mls import ConnectedComponentSegmenter as C, SceneSegmenter; "
    "X = np.random.default_rng(0).random((300, 3)) * 4; "
    "seg = C(max_distance=0.3, min_points=1); "
    "print(SceneSegmenter(segmenter=seg).fit(X).n_segments_)"
)

# a tiny scan for ``sklearn-mls segment`` (written in the current folder)
_TINY_SCAN = (
    "import numpy as np; "
    "from sklearn_mls.datasets import write_las; "
    "rng = np.random.default_rng(0); "
    "write_las('tiny.las', np.vstack([rng.uniform(0, 10, (400, 3)) * [1, 1, 0], "
    "rng.normal(5, 0.1, (100, 3)) + [0, 0, 1]]))"
)


def _numba_files(folder):
    return sorted(
        p for pattern in ("*.nbi", "*.nbc") for p in Path(folder).rglob(pattern)
    )


def _clean_env(tmp_path, **extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.pop("PYTHONPATH", None)
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    env.update(extra)
    return env


def test_cache_root_rules(monkeypatch, tmp_path):
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if sys.platform not in ("win32", "darwin"):
        assert _jit.cache_root() == str(tmp_path / "sklearn_mls" / "numba")
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "given"))
    assert _jit.cache_root() == str(tmp_path / "given")


def test_njit_matches_numba_and_caches_outside_package(monkeypatch, tmp_path):
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "kernel_mod.py"
    src.write_text(
        "from sklearn_mls._jit import njit\n"
        "@njit(cache=True, nogil=True)\n"
        "def twice(a):\n"
        "    return 2 * a\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import kernel_mod

    np.testing.assert_array_equal(kernel_mod.twice(np.arange(3)), [0, 2, 4])
    assert _numba_files(tmp_path / "cache"), "no cache entry written"
    assert not (tmp_path / "__pycache__").exists() or not _numba_files(
        tmp_path / "__pycache__"
    )
    assert kernel_mod.twice.stats.cache_path.startswith(str(tmp_path / "cache"))


def test_unwritable_cache_compiles_without_cache(monkeypatch, tmp_path):
    import numba

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(blocker / "sub"))

    @_jit.njit(cache=True)
    def add(a, b):
        return a + b

    assert add(1, 2) == 3  # defined in a test body: numba could not cache it


def test_import_and_compile_write_nothing_into_the_package(tmp_path):
    before = set(_numba_files(Path(sklearn_mls.__file__).parent))
    env = _clean_env(tmp_path, PYTHONPATH=str(REPO))
    subprocess.run([sys.executable, "-c", _COMPILE], env=env, check=True, cwd=tmp_path)
    assert set(_numba_files(Path(sklearn_mls.__file__).parent)) == before
    assert _numba_files(tmp_path / "xdg" / "sklearn_mls" / "numba")


def _venv_with_our_dependencies(where):
    """A bare venv that sees this interpreter's packages but not sklearn_mls."""
    venv.create(where, with_pip=False)
    python = where / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    mirror = where / "parent-packages"
    mirror.mkdir()
    for parent in site.getsitepackages():
        for entry in Path(parent).iterdir():
            name = entry.name.lower()
            skip = name.startswith(("sklearn_mls", "sklearn-mls", "__editable__"))
            if skip or name.endswith(".pth") or (mirror / entry.name).exists():
                continue
            (mirror / entry.name).symlink_to(entry)
    Path(purelib, "_parent_packages.pth").write_text(f"{mirror}\n")
    return python, Path(purelib)


@pytest.mark.slow
def test_reinstall_editable_after_compiling_an_installed_copy(tmp_path):
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    shutil.copytree(REPO / "sklearn_mls", src / "sklearn_mls", ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    python, purelib = _venv_with_our_dependencies(tmp_path / "venv")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env = _clean_env(tmp_path)
    pip = [python, "-m", "pip", "install", "-q", "--no-deps", "--no-index"]
    pip += ["--no-build-isolation"]

    def run(*cmd):
        done = subprocess.run(
            list(cmd), env=env, cwd=outside, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stdout + done.stderr
        return done.stdout

    run(*pip, str(src))
    installed = purelib / "sklearn_mls"
    assert installed.is_dir()
    run(python, "-c", _COMPILE)
    assert not _numba_files(installed)
    assert _numba_files(tmp_path / "xdg" / "sklearn_mls" / "numba")

    run(*pip, "-e", str(src))
    # a leftover folder would shadow the editable install ("cannot import name
    # ... (unknown location)"): the command and the import must work from here
    script = python.parent / ("sklearn-mls.exe" if os.name == "nt" else "sklearn-mls")
    assert "usage: sklearn-mls" in run(str(script), "--help")
    run(python, "-c", _COMPILE)
    run(python, "-c", _TINY_SCAN)
    run(str(script), "segment", "tiny.las", "-o", "out", "-q", "--min-points", "5")
    assert (outside / "out" / "tiny_segmented.las").is_file()
    where = run(python, "-c", "import sklearn_mls; print(sklearn_mls.__file__)")
    assert Path(where.strip()).parent == src / "sklearn_mls"
    assert not installed.exists(), sorted(map(str, installed.rglob("*")))
    assert not _numba_files(src / "sklearn_mls")
