"""The HTML report (omms.html, ``omms report``) opened in a real headless Chromium.

Debian's ``chromium`` and ``chromium-driver`` drive it through selenium: the page of a
real short run, of a batch folder and of two runs is loaded from file://, and the test
checks what a reader would: no console errors, every plot drawn, a zoom and a hover that
work, nothing fetched from a network; a screenshot of each page is kept in
``$OMMS_TEST_ARTIFACTS`` (default tests/artifacts/). Without the browser the browser
tests skip, unless ``OMMS_REQUIRE_BROWSER=1`` (CI), where they fail.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import time

import numpy as np
import pytest

from omms import scenario as sc
from omms.cli import main
from omms.html import write_report
from omms.report import write_run

ARTIFACTS = os.environ.get("OMMS_TEST_ARTIFACTS") or os.path.join(os.path.dirname(__file__),
                                                                  "artifacts")
#: A full-length paper run's report must stay under this (the brief: about 10 MB).
MAX_BYTES = 10e6
#: The figures of a run page (omms.figures.spec's Figs. 10-27, as omms.html.PLOTS, and the
#: top view).
RUN_PLOTS = ["plot-fig10-12", "plot-fig13", "plot-fig14", "plot-fig15", "plot-fig16",
             "plot-fig17", "plot-fig18", "plot-fig19", "plot-fig20", "plot-fig21",
             "plot-fig22", "plot-fig23", "plot-fig24", "plot-fig25", "plot-fig26",
             "plot-fig27", "plot-top-view"]


def _browser_missing() -> str | None:
    """Why the browser tests cannot run here, None if they can."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    for exe in ("chromium", "chromedriver"):
        if shutil.which(exe) is None:
            return f"{exe} is not on PATH (apt-get install chromium chromium-driver)"
    return None


@pytest.fixture(scope="module")
def driver():
    why = _browser_missing()
    if why:
        if os.environ.get("OMMS_REQUIRE_BROWSER") == "1":
            pytest.fail(f"OMMS_REQUIRE_BROWSER=1 but {why}")
        pytest.skip(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000"):
        opts.add_argument(arg)
    opts.binary_location = shutil.which("chromium")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    drv.set_page_load_timeout(120)
    yield drv
    drv.quit()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two real short runs: the paper's (ideal sensors, known disturbance) and the
    realistic one (hardware sensors, observer), 15 s each."""
    root = tmp_path_factory.mktemp("html_runs")
    out = {}
    for name in ("paper", "realistic"):
        folder = str(root / name)
        write_run(sc.load(name, ["sim.duration=15"]), folder, figures=False)
        out[name] = folder
    return out


def _open(driver, path: str, timeout: float = 90.0) -> dict:
    """Load ``path`` and wait until every plot of the page has rendered; returns
    ``{"plots": N, "log": [browser log entries]}``."""
    driver.get_log("browser")                       # drop what an earlier page left
    driver.get("file://" + os.path.abspath(path))
    end = time.monotonic() + timeout
    while True:
        n, done = driver.execute_script(
            "return [document.body.getAttribute('data-plots'),"
            " document.body.getAttribute('data-rendered')]")
        if n is not None and n == done:
            break
        assert time.monotonic() < end, f"plots not rendered after {timeout:g} s: {done}/{n}"
        time.sleep(0.1)
    return {"plots": int(n), "log": driver.get_log("browser")}


def _assert_no_errors(log: list[dict]) -> None:
    severe = [e for e in log if e.get("level") == "SEVERE"]
    assert not severe, f"console errors: {severe}"


def _traces_per_plot(driver) -> dict[str, int]:
    """Drawn traces in each chart of the page: SVG groups of scatter or bar traces of a
    plotly figure, series with a drawn element of an inline SVG chart (omms.html.svg)."""
    return driver.execute_script(
        "var out = {}; document.querySelectorAll('.js-plotly-plot').forEach(function(gd){"
        " out[gd.id] = gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace').length;"
        "}); document.querySelectorAll('svg.chart').forEach(function(svg){"
        " out[svg.id] = Array.from(svg.querySelectorAll('g.series')).filter(function(g){"
        "   return g.children.length > 0; }).length;"
        "}); return out;")


def _assert_offline(driver, path: str) -> None:
    """No http(s) script or stylesheet in the file; nothing but the file itself loaded."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", text, flags=re.I):
        assert not re.search(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", tag, re.I), tag
    loaded = driver.execute_script(
        "return performance.getEntriesByType('resource').map(function(e){return e.name;})")
    remote = [u for u in loaded if not u.startswith(("file:", "data:", "blob:"))]
    assert not remote, f"the page fetched {remote}"


def _screenshot(driver, name: str, at: str) -> str:
    """A PNG of the window scrolled to element ``at`` into the artifacts folder; asserts
    it is a picture, not a blank. (The window, not the whole page: a page-long capture
    re-lays out every plot and costs 5-10 s.)"""
    from selenium.webdriver.common.by import By
    os.makedirs(ARTIFACTS, exist_ok=True)
    path = os.path.join(ARTIFACTS, name)
    driver.execute_script("arguments[0].scrollIntoView()", driver.find_element(By.ID, at))
    assert driver.save_screenshot(path)
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread
    img = imread(path)[..., :3]
    assert img.shape[0] >= 600 and img.shape[1] >= 1000, img.shape
    # Not blank: many colours (plot lines, text, tables) and not one flat tone.
    colours = np.unique((img[::2, ::2] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50 and float(img.std()) > 0.05, (len(colours), float(img.std()))
    return path


def _zoom(driver, plot_id: str, lo: float, hi: float) -> tuple[list, list]:
    """Zoom the time axis of one plot as its zoom tool does (Plotly.relayout); returns
    the first and the last panel's x range after it."""
    return driver.execute_async_script(
        "var gd = document.getElementById(arguments[0]), done = arguments[3];"
        "Plotly.relayout(gd, {'xaxis.range': [arguments[1], arguments[2]]}).then(function(){"
        " var keys = Object.keys(gd._fullLayout).filter(function(k){"
        "   return /^xaxis\\d*$/.test(k); }).sort();"
        " done([gd.layout.xaxis.range, gd._fullLayout[keys[keys.length - 1]].range]);});",
        plot_id, lo, hi)


def _hover(driver, plot_id: str) -> str:
    """Move the mouse onto the middle of a plot's first panel; returns the hover label."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    gd = driver.find_element(By.ID, plot_id)
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", gd)
    drag = gd.find_element(By.CSS_SELECTOR, ".nsewdrag")
    ActionChains(driver).move_to_element(drag).pause(0.2).move_by_offset(5, 0).perform()
    end = time.monotonic() + 10
    text = ""
    while time.monotonic() < end and not text:
        text = driver.execute_script(
            "var h = arguments[0].querySelector('.hoverlayer');"
            "return h ? h.textContent : '';", gd)
        time.sleep(0.1)
    return text


# ----------------------------------------------------------------------------- browser


def test_run_report_in_chromium(driver, runs):
    path = write_report([runs["paper"]], None)
    assert path == os.path.join(runs["paper"], "report.html")
    page = _open(driver, path)
    _assert_no_errors(page["log"])
    traces = _traces_per_plot(driver)
    assert sorted(traces) == sorted(RUN_PLOTS)          # every figure has its plot
    assert page["plots"] == len(RUN_PLOTS)
    assert all(n > 0 for n in traces.values()), traces
    # The claims table: one row per claim of summary.json, "not assessed" where null.
    with open(os.path.join(runs["paper"], "summary.json")) as fh:
        claims = json.load(fh)["claims"]
    rows = driver.execute_script("return document.querySelectorAll('table.claims tbody tr')"
                                 ".length")
    assert rows == len(claims)
    na = driver.execute_script("return document.querySelectorAll('table.claims td.na').length")
    assert na == sum(1 for c in claims if c["holds"] is None) > 0   # a 15 s run
    # A zoom on Fig. 18: the range is the one asked for, and the panels below follow it.
    first, last = _zoom(driver, "plot-fig18", 2.0, 4.0)
    assert first == pytest.approx([2.0, 4.0]) and last == pytest.approx([2.0, 4.0])
    # A hover on Fig. 26 shows a label with a value.
    label = _hover(driver, "plot-fig26")
    assert re.search(r"\d", label), f"no hover label: {label!r}"
    _assert_no_errors(driver.get_log("browser"))
    _assert_offline(driver, path)
    _screenshot(driver, "report_run.png", "plot-fig10-12")


def test_sensors_and_observer_plots_in_chromium(driver, runs):
    """The realistic run (hardware sensors, observer) adds measured against true errors
    and the estimates against the true disturbance: the PNGs' own figures
    (omms.figures.sensing), under their names."""
    path = write_report([runs["realistic"]], os.path.join(runs["realistic"], "r.html"))
    page = _open(driver, path)
    _assert_no_errors(page["log"])
    traces = _traces_per_plot(driver)
    for extra in ("plot-sensors_eo", "plot-sensors_e", "plot-observer_taud",
                  "plot-observer_fd"):
        assert traces.get(extra, 0) > 0, traces
    names = driver.execute_script(
        "return document.getElementById('plot-sensors_e').data.map(function(t){return t.name;})")
    assert any("measured" in n for n in names) and any("true" in n for n in names)
    # Section 5.2's bounds, measured and true, where the run's summary has them.
    with open(os.path.join(runs["realistic"], "summary.json")) as fh:
        bounds = json.load(fh).get("section_5_2") or []
    rows = driver.execute_script("var s = document.getElementById('section-5-2');"
                                 "return s ? s.querySelectorAll('tbody tr').length : 0;")
    assert rows == len(bounds)


def test_two_runs_overlaid_in_chromium(driver, runs, tmp_path):
    out = str(tmp_path / "two.html")
    assert write_report([runs["paper"], runs["realistic"]], out) == out
    page = _open(driver, out)
    _assert_no_errors(page["log"])
    traces = _traces_per_plot(driver)
    assert all(n > 0 for n in traces.values()) and "plot-fig18" in traces, traces
    # Each overlay panel holds both runs: the trace names are the two scenarios.
    names = driver.execute_script(
        "return document.getElementById('plot-fig18').data.map(function(t){return t.name;})")
    assert {"paper", "realistic"} <= set(names)
    first, last = _zoom(driver, "plot-fig24", 5.0, 8.0)
    assert first == pytest.approx([5.0, 8.0]) and last == pytest.approx([5.0, 8.0])
    _assert_offline(driver, out)
    _screenshot(driver, "report_two_runs.png", "plot-fig18")


def test_batch_report_in_chromium(driver, tmp_path):
    from omms.batch import run_batch
    folder = str(tmp_path / "batch")
    run_batch(sc.load("paper"), 3, folder, vary=["robot.platform.m=uniform(8,11)"],
              workers=1, duration=12.0)
    path = write_report([folder], None)
    page = _open(driver, path)
    _assert_no_errors(page["log"])
    traces = _traces_per_plot(driver)
    with open(os.path.join(folder, "summary.json")) as fh:
        summary = json.load(fh)
    # A histogram per signal (e1: its four metrics in one figure), each drawn.
    assert "hist-e1" in traces and traces["hist-e1"] == 4
    assert all(n > 0 for n in traces.values()), traces
    assert page["plots"] == len(traces)
    # Each metric's worst run links to that run's row, which shows its drawn mass.
    links = driver.execute_script(
        "return Array.from(document.querySelectorAll('table.metrics a')).map(function(a){"
        " return [a.getAttribute('href'), !!document.getElementById("
        "   a.getAttribute('href').slice(1))]; })")
    assert len(links) == len(summary["metrics"]) and all(ok for _h, ok in links)
    header = driver.execute_script(
        "return Array.from(document.querySelectorAll('table.runs th')).map(function(h){"
        " return h.textContent; })")
    assert "robot.platform.m" in header
    assert driver.execute_script("return document.querySelectorAll('table.runs tbody tr')"
                                 ".length") == 3
    # A table and small inline SVG charts: no plotly.js (4.8 MB) on this page.
    assert driver.execute_script("return typeof Plotly") == "undefined"
    assert os.path.getsize(path) < 1e6
    _assert_offline(driver, path)
    _screenshot(driver, "report_batch.png", "histograms")


# ----------------------------------------------------------------------------- no browser


def test_full_length_run_stays_small(tmp_path):
    """The whole paper path (23,138 steps x 80 columns): the page stays under 10 MB and
    still draws every figure, chattering kept by the min/max envelope."""
    folder = str(tmp_path / "full")
    write_run(sc.load("paper"), folder, figures=False)
    path = write_report([folder], str(tmp_path / "full.html"))
    size = os.path.getsize(path)
    assert size < MAX_BYTES, f"{size / 1e6:.1f} MB"
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    blob = text[text.index('id="omms-figures">') + len('id="omms-figures">'):]
    figs = json.loads(blob[:blob.index("</script>")])
    assert [f["id"] for f in figs] == RUN_PLOTS
    fd = next(f for f in figs if f["id"] == "plot-fig10-12")
    # Reduced to bins (min and max curves, the band between them), not every sample.
    assert any(t.get("fill") == "tonexty" for t in fd["data"])
    import base64
    x = np.frombuffer(base64.b64decode(fd["data"][0]["x"]["bdata"]), "<f4")
    assert 500 <= x.size <= 4000 and x[-1] > 230.0      # the whole run, 231 s


def test_compare_folder_report(tmp_path):
    """omms compare keeps no time series: its table and metric bars, and a note saying so."""
    from omms.report.compare import compare
    folder = str(tmp_path / "cmp")
    compare([sc.load("paper"), sc.load("paper_unknown")], folder, figures=False, duration=3.0)
    path = write_report([folder], None)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    assert "paper_unknown" in text and 'id="bars-0"' in text
    assert "keeps no time series" in text
    # Its bars are inline SVG: no script at all, no plotly.js.
    assert "<script" not in text and os.path.getsize(path) < 200e3


def test_compare_html_overlays_the_runs_it_holds_in_memory(tmp_path, capsys):
    """``omms compare --html``: the runs are still in memory, so their signals are overlaid."""
    folder = str(tmp_path / "cmp")
    assert main(["compare", "paper", "paper_unknown", "--duration", "3", "--no-figures",
                 "--html", "--out", folder]) == 0
    with open(os.path.join(folder, "report.html"), encoding="utf-8") as fh:
        text = fh.read()
    assert "keeps no time series" not in text
    blob = text[text.index('id="omms-figures">') + len('id="omms-figures">'):]
    figs = json.loads(blob[:blob.index("</script>")])
    e1 = next(f for f in figs if f["id"] == "plot-fig17")
    names = {t.get("name") for t in e1["data"]}
    assert any("paper_unknown" in str(n) for n in names), names


def test_cli_report(runs, tmp_path, capsys):
    out = str(tmp_path / "cli.html")
    assert main(["report", runs["paper"], "--out", out]) == 0
    assert capsys.readouterr().out.strip() == out and os.path.getsize(out) > 1e6


@pytest.mark.parametrize("make", ["missing", "empty", "batch_and_run"])
def test_cli_report_bad_folder(make, runs, tmp_path, capsys):
    bad = str(tmp_path / "nothing")
    if make == "empty":
        os.makedirs(bad)
    if make == "batch_and_run":
        os.makedirs(bad)
        with open(os.path.join(bad, "runs.csv"), "w") as fh:
            fh.write("run,seed,status\n")
        with open(os.path.join(bad, "batch.toml"), "w") as fh:
            fh.write("runs = 1\n")
    args = ["report", bad] + ([runs["paper"]] if make == "batch_and_run" else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: RUN_DIR: {bad} "), err
