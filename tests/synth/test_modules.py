"""The layout of lct_opt/synth: where each backend lives and which names each module exports.

Invariants of the package, not numbers: cvxpy is imported in one module and only when an LMI is
solved (style.md, lesson 5: each backend stays in its module), and the public names of the LMI
route stay importable from lct_opt.synth.lmi, where callers have always found them.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import lct_opt
import lct_opt.synth as synth
from lct_opt.synth import lmi, lmi_df, lmi_options, lqr_sdp

PACKAGE = Path(lct_opt.__file__).parent


def _imported_modules(path: Path) -> set[str]:
    """Top-level names of every module imported anywhere in a file (lazy imports included)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_cvxpy_is_imported_only_by_the_sdp_helpers() -> None:
    users = {
        path.relative_to(PACKAGE).as_posix()
        for path in PACKAGE.rglob("*.py")
        if "cvxpy" in _imported_modules(path)
    }
    assert users == {"synth/_sdp.py"}


def test_importing_the_lmi_modules_does_not_import_cvxpy() -> None:
    # A fresh interpreter: this test process may already have solved an SDP.
    code = (
        "import sys\n"
        "import lct_opt.synth, lct_opt.synth.lmi, lct_opt.synth.lmi_df, lct_opt.synth.lqr_sdp\n"
        "print('cvxpy' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert out.stdout.strip() == "False"


def test_lmi_reexports_are_the_owning_modules_objects() -> None:
    owners = {
        "STRUCTURES": lmi_options,
        "LmiOptions": lmi_options,
        "LqrLmiResult": lqr_sdp,
        "are_residual": lqr_sdp,
        "lqr_lmi": lqr_sdp,
        "df_applicable": lmi_df,
    }
    assert set(lmi.__all__) == {*owners, "solve_lmi"}
    for name, owner in owners.items():
        assert getattr(lmi, name) is getattr(owner, name), name
    for name in ("LmiOptions", "LqrLmiResult", "are_residual", "lqr_lmi", "solve_lmi"):
        assert getattr(synth, name) is getattr(lmi, name), name
