"""The README's quick start runs as written (in a fresh interpreter)."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_quick_start_runs():
    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no python quick start"
    code = "\n".join(blocks) + "\nprint('predicted', model.predict(X[:3]))\n"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "predicted" in out.stdout


def test_readme_has_the_two_setup_commands():
    text = README.read_text()
    bash = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    assert "sklearn-mls demo" in bash[0]
    assert "python -m pytest" in bash[1]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python -m pytest -n 2" in bash[1] and "python -m pytest -n 2" in ci
