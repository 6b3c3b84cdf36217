"""The README's two commands, exactly as written, in order, in a fresh clone with a fresh venv.

The first command installs the tool and runs the main job; it must succeed, write a whole
report where the README says (the same sections and claims as the committed copy in
``reports/thesis-reproduction/``, which is therefore current), and leave the checkout clean (no
tracked file changed, nothing untracked outside .gitignore). The install is a real one: from
an unrelated directory the venv imports the installed copy, not the checkout, and the commands
that read package data (thesis data, C templates) work there. The second command is the test
command CI runs on a clean clone; here it runs after the first one, exactly as written, with
pytest's own ``PYTEST_ADDOPTS`` narrowing the selection to the ``smoke`` tests (the full suite
is what CI runs), so what the first command leaves behind cannot break it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.sbw_design.report.helpers import check_committed_is_current, check_report

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(os.environ.get("SBW_README_E2E_INNER") == "1",
                                 reason="already inside the README end-to-end run")]


def readme_commands() -> list[str]:
    """The shell lines of the README's first code block."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"```(?:bash|sh)\n(.*?)```", text, flags=re.S)
    assert m, "README has no bash block"
    return [ln for ln in m.group(1).splitlines() if ln.strip() and not ln.startswith("#")]


def test_readme_has_exactly_two_commands() -> None:
    cmds = readme_commands()
    assert len(cmds) == 2, cmds
    assert "./scripts/test" in cmds[1]
    assert (ROOT / ".ci" / "run").read_text().rstrip().endswith("exec ./scripts/test")


def _run(cmd: str, cwd: Path, timeout: float, **env: str) -> subprocess.CompletedProcess[str]:
    e = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    e["PATH"] = os.pathsep.join(p for p in e.get("PATH", "").split(os.pathsep)
                                if ".venv" not in p)
    e.update(env, SBW_README_E2E_INNER="1")
    return subprocess.run(["bash", "-c", cmd], cwd=cwd, env=e, capture_output=True, text=True,
                          timeout=timeout)


def _installed_copy_works_elsewhere(venv: Path, elsewhere: Path) -> None:
    elsewhere.mkdir()
    where = _run(f"{venv}/bin/python -c 'import sbw_design, codegen; print(sbw_design.__file__);"
                 f" print(codegen.__file__)'", elsewhere, timeout=120)
    assert where.returncode == 0 and all(str(venv) in w for w in where.stdout.split()), where
    for cmd in ("plant show sbw2 --T 0.01", "synth --theorem 5.2 --T 0.01 -o k.json",
                "codegen --gains k.json --target c-double -o c"):
        r = _run(f"{venv}/bin/sbw-design {cmd}", elsewhere, timeout=300)
        assert r.returncode == 0, (cmd, (r.stdout + r.stderr)[-2000:])
    assert (elsewhere / "c" / "sbw_ctrl.c").is_file()
    # the report's data-driven sections find their data in the installed package
    code = ("from sbw_design.report.build import compute_results as c; "
            "d = c(quick=True, workers=1, only=('plant', 'errata'))['sections']['errata']['data'];"
            " assert d['n_assumptions'] > 0 and d['n_errata'] > 0, d")
    r = _run(f'{venv}/bin/python -c "{code}"', elsewhere, timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]


def test_readme_commands_in_a_fresh_clone(tmp_path: Path) -> None:
    if shutil.which("git") is None:
        pytest.skip("git not installed")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", "--no-local", str(ROOT), str(clone)], check=True)
    first, second = readme_commands()
    r = _run(first, clone, timeout=1500)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    fresh = check_report(clone / "sbw-report", quick=False)
    check_committed_is_current(fresh, clone / "reports" / "thesis-reproduction")
    _installed_copy_works_elsewhere(clone / ".venv", tmp_path / "elsewhere")
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True,
                            text=True, check=True).stdout
    assert status == "", f"the main job left the checkout dirty:\n{status}"
    r = _run(second, clone, timeout=1500, PYTEST_ADDOPTS="-m smoke -p no:cacheprovider")
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    assert " passed" in r.stdout, r.stdout[-2000:]
