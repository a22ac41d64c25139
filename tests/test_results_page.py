"""report.html: a self-contained page with the tables, the figures and the provenance; and its
screenshot in headless Chromium (skipped where there is none)."""

from __future__ import annotations

import base64
import re
import shutil

import pytest

from benchmarks import cli
from benchmarks.screenshot import BROWSERS, find_browser


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    code = cli.main(["run", "--quick", "--policies", "lqr-integral,repaired-hybrid-ndi",
                     "--scenarios", "pitch-hybrid", "--seeds", "2", "--workers", "1",
                     "--no-progress", "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


@pytest.mark.slow
def test_report_html_holds_the_tables_figures_and_provenance(results):
    page = (results / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    for heading in ("Headline</h2>", "Constraints (pitch-hybrid)</h2>", "Stability margins</h2>",
                    "Table 4 beside our measurements (paper-hybrid)</h2>"):  # fmt: skip
        assert heading in page
    assert page.count("<table>") >= 5
    assert "<td>lqr-integral</td>" in page and "peak load factor (g)" in page
    assert "lower GM (dB)" in page and "stable" in page
    assert "config hash" in page and "commit:" in page and "versions:" in page
    figures = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(figures) == len(list((results / "figures").glob("*.png"))) > 0
    assert base64.b64decode(figures[0])[:8] == b"\x89PNG\r\n\x1a\n"
    # opens without a network: nothing is fetched from anywhere
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "<script" not in page and "<link" not in page


@pytest.mark.slow
def test_the_screenshot_command_renders_the_page(results, tmp_path):
    if not any(shutil.which(b) for b in BROWSERS):
        pytest.skip(f"no Chromium on PATH (looked for {', '.join(BROWSERS)}): "
                    "apt-get install -y chromium")  # fmt: skip
    png = tmp_path / "page.png"
    code = cli.main(["screenshot", str(results / "report.html"), str(png), "--width", "800",
                     "--height", "600"])  # fmt: skip
    assert code == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(data[16:20], "big") == 800  # the IHDR width


def test_without_chromium_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(ValueError, match="apt-get install -y chromium"):
        find_browser()


def test_a_missing_page_is_refused_by_name(tmp_path, capsys):
    assert cli.main(["screenshot", str(tmp_path / "nowhere.html"), str(tmp_path / "x.png")]) == 2
    assert "nowhere.html" in capsys.readouterr().err
