"""The test suite's own rules, checked on its source: a dependency of the package is imported
directly, never behind a guard that could only skip (a missing dependency is a broken install,
and the import error says so)."""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parents[1]
# distribution names whose import name differs
IMPORT_NAMES = {"rerun-sdk": "rerun", "python-flint": "flint"}
GUARDS = {"importorskip", "need_module"}


def _hard_dependencies() -> set[str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {re.match(r"[A-Za-z0-9_.\-]+", d).group(0).lower() for d in deps}
    return {IMPORT_NAMES.get(n, n.replace("-", "_")) for n in names}


def _guarded_modules(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)):
            continue
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
        if name in GUARDS and isinstance(node.args[0].value, str):
            out.append((node.lineno, node.args[0].value))
    return out


def test_the_hard_dependencies_are_read():
    assert {"numpy", "scipy", "control", "matplotlib", "rerun", "pandas", "flint"} <= _hard_dependencies()


def test_no_guard_on_a_hard_dependency():
    hard = _hard_dependencies()
    found = [(p.name, line, mod) for p in sorted(TESTS.glob("*.py")) for line, mod in _guarded_modules(p)
             if mod.split(".")[0] in hard]
    assert not found, f"guards that can only skip on a broken install: {found}"
    # the scan sees the guards that are legitimate (optional tools of the test extra)
    assert any(mod == "heyoka" for p in TESTS.glob("*.py") for _, mod in _guarded_modules(p))
