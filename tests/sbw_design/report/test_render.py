"""The committed report renders in headless Chromium: every figure loads, failures are visible.

A probe page (test-only, in a temp dir) loads the report in an iframe and reports what the
browser saw (broken images, tables, failed-check cells) through ``--dump-dom``; a screenshot is
taken as well and checked not to be blank.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

COMMITTED = Path(__file__).resolve().parents[3] / "reports" / "thesis-reproduction"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [pytest.mark.smoke,
              pytest.mark.skipif(CHROMIUM is None,
                                 reason="chromium not installed (scripts/test installs it)")]

PROBE = """<!doctype html><html><body><pre id="out">pending</pre>
<iframe id="f" src="index.html" style="width:1200px;height:800px"></iframe>
<script>
window.addEventListener("load", function () {
  var d = document.getElementById("f").contentDocument;
  var imgs = Array.prototype.slice.call(d.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                .map(function (i) { return i.getAttribute("src"); });
  document.getElementById("out").textContent = JSON.stringify({
    title: d.title, images: imgs.length, broken: bad,
    tables: d.querySelectorAll("table").length, fails: d.querySelectorAll(".fail").length,
    height: d.documentElement.scrollHeight});
});
</script></body></html>
"""


def _chromium(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                           "--allow-file-access-from-files", "--virtual-time-budget=15000",
                           *args], capture_output=True, text=True, timeout=120)


def _probe(report_dir: Path, tmp: Path) -> dict:
    site = tmp / "site"
    shutil.copytree(report_dir, site)
    (site / "probe.html").write_text(PROBE)
    r = _chromium("--dump-dom", (site / "probe.html").as_uri())
    m = re.search(r'<pre id="out">([^<]*)</pre>', r.stdout)
    assert m, r.stderr[-2000:]
    return json.loads(m.group(1))


def test_committed_report_renders(tmp_path) -> None:
    seen = _probe(COMMITTED, tmp_path)
    results = json.loads((COMMITTED / "results.json").read_text())
    n_png = len(list(COMMITTED.glob("*.png")))
    assert seen["broken"] == []
    assert seen["images"] == n_png  # every figure shipped is shown
    assert seen["fails"] == sum(c["status"] == "FAIL" for c in results["checks"])
    assert seen["tables"] >= len(results["sections"])
    assert seen["height"] > 2000
    shot = tmp_path / "shot.png"
    _chromium(f"--screenshot={shot}", "--window-size=1200,2400",
              (COMMITTED / "index.html").as_uri())
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[0] >= 2000 and float(np.std(img[..., :3])) > 0.02  # not a blank page


def test_probe_detects_a_broken_figure(tmp_path) -> None:
    """The check can fail: a report whose figure is missing is caught."""
    broken = tmp_path / "broken"
    shutil.copytree(COMMITTED, broken)
    victim = sorted(broken.glob("*.png"))[0]
    victim.unlink()
    seen = _probe(broken, tmp_path)
    assert seen["broken"] == [victim.name]
