"""The documentation site: its tools install without the package (a dependency group equal to the
docs extra), and its pages render their math with no network (MathJax shipped in _static).

The site is the one tools/test.sh builds into build/docs before it runs pytest; under CI=true a
missing site or browser fails here."""

from __future__ import annotations

import shutil
import subprocess
import tomllib
from pathlib import Path

from conftest import missing_tool

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "build" / "docs"


def test_docs_group_is_the_docs_extra():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["dependency-groups"]["docs"] == meta["project"]["optional-dependencies"]["docs"]


def test_math_renders_offline():
    page = SITE / "guide" / "method.html"
    if not page.is_file():
        missing_tool(f"{page} is not built (tools/test.sh builds the docs before pytest)")
    html = page.read_text()
    assert "_static/mathjax/tex-chtml.js" in html and "cdn.jsdelivr" not in html
    assert (SITE / "_static" / "mathjax" / "tex-chtml.js").is_file()
    exe = shutil.which("chromium")
    if exe is None:
        missing_tool("chromium is not installed (apt-get install chromium)")
    # every host name fails to resolve: what renders, renders from the files alone
    dom = subprocess.run([exe, "--headless", "--no-sandbox", "--host-resolver-rules=MAP * ~NOTFOUND",
                          "--virtual-time-budget=20000", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=180).stdout
    typeset = dom.count("<mjx-container")
    # method.md has a display formula and about twenty inline ones, each one typeset by MathJax
    assert typeset >= 10, f"{typeset} formulas typeset offline"
    assert "<mjx-merror" not in dom  # no formula failed to typeset
