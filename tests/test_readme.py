"""The README keeps its promises: its first two commands, and its Python API example runs."""

from __future__ import annotations

import re
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_opens_with_install_and_test_commands():
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert block[0].startswith("pip install") and "&& lct-opt " in block[0]
    assert block[1] == "python -m pytest -q"
    assert (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text().count(block[1]) >= 1


def test_python_api_example_runs(tmp_path, monkeypatch, capsys):
    section = README.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "exact stationary RMS" in out and "stable: True" in out
    assert list(tmp_path.iterdir()) == []  # the example writes nothing
