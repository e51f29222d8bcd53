"""The tuning page of the HTML report: ``omms report`` on an ``omms tune`` folder.

A real small study is made once (5 trials of 2 s runs, so that the importance is
computed) with the command line; its page must hold the optimisation history, one
scatter per searched parameter and the validation's numbers, and work offline. It is
then opened in a headless Chromium, as tests/test_html_report.py opens its pages (the
browser tests skip without chromium, chromedriver or selenium, unless
``OMMS_REQUIRE_BROWSER=1``). ``paper`` cannot be the study's scenario: its actuators have
no limits, so the chattering index is NaN and every trial scores omms.tune.FAILURE.
"""
from __future__ import annotations

import csv
import html
import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

pytest.importorskip("optuna")

from omms.cli import main  # noqa: E402
from omms.sim.experiment import PAPER_BOUNDS  # noqa: E402
from omms.html import write_report  # noqa: E402
from omms.tune import FAILURE  # noqa: E402
# The browser fixture and helpers of the other report pages: one way to open a page.
from test_html_report import (_assert_no_errors, _assert_offline, _open,  # noqa: E402,F401
                              _screenshot, _traces_per_plot, driver)

SCEN = "realistic_ideal_sensors"
PARAMS = ("controller.gains.Q", "controller.gains.K[0]")
#: The study (as tests/test_tune.py's SMALL: errors judged from 1 s of 2 s runs).
STUDY = ["tune", SCEN, "--trials", "5", "--seeds", "1", "--holdout", "1", "--duration", "2",
         "--transient", "1", "--workers", "1", "--quiet",
         "--vary", "controller.gains.Q=loguniform(10,100)",
         "--vary", "controller.gains.K[0]=uniform(2,6)"]
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _g(v) -> str:
    """A number as the page writes it (4 significant digits; a dash for none)."""
    return "—" if v is None else f"{v:.4g}"


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> str:
    out = str(tmp_path_factory.mktemp("html_tune") / "study")
    p = subprocess.run([sys.executable, "-m", "omms.cli", *STUDY, "--out", out], env=ENV,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == os.path.join(out, "best.toml")
    return out


def _copy(study: str, dest) -> str:
    """A copy of the study to change (the module's study stays as omms tune wrote it)."""
    out = str(dest / "study")
    shutil.copytree(study, out, ignore=shutil.ignore_patterns("*.html"))
    return out


def _read(path: str) -> str:
    with open(path, encoding="utf-8") as fh:
        return fh.read()


_SVG = "{http://www.w3.org/2000/svg}"


def _value(v: str):
    """A ``data-x``/``data-y`` attribute: a number, else the text (a category)."""
    try:
        return float(v)
    except ValueError:
        return v


def _charts(text: str) -> list[dict]:
    """The page's inline SVG charts (omms.html.svg), read from their elements: per chart
    its id, its axes' log flags, each series by name (kind, symbol, the points' x and y)
    and the reference lines (axis, value, legend name, drawn position)."""
    out = []
    for m in re.finditer(r'<svg class="chart".*?</svg>', text, re.S):
        root = ET.fromstring(m.group(0))
        ax = root.find(f"{_SVG}g[@class='axes']")
        series = {}
        for g in root.iter(f"{_SVG}g"):
            if g.get("class") != "series":
                continue
            xs, ys = [], []
            for el in g.iter():
                if el.get("class") == "pt":
                    xs.append(_value(el.get("data-x")))
                    ys.append(_value(el.get("data-y")))
                elif el.get("class") == "line":
                    xs, ys = json.loads(el.get("data-x")), json.loads(el.get("data-y"))
            series[g.get("data-name")] = {"kind": g.get("data-kind"), "x": xs, "y": ys,
                                          "symbol": g.get("data-symbol")}
        refs = [{"axis": ln.get("data-axis"), "value": float(ln.get("data-value")),
                 "name": ln.get("data-name"), "y1": float(ln.get("y1"))}
                for ln in root.iter(f"{_SVG}line") if ln.get("class") == "ref"]
        out.append({"id": root.get("id"), "xlog": ax.get("data-xlog") == "1",
                    "ylog": ax.get("data-ylog") == "1", "axes": dict(ax.attrib),
                    "series": series, "refs": refs})
    return out


def _table(text: str, cls: str) -> list[list[str]]:
    """The body cells (as text) of the page's ``<table class=cls>``."""
    m = re.search(rf'<table class="{cls}">(.*?)</table>', text, re.S)
    assert m, f"no table {cls}"
    body = m.group(1).split("<tbody>", 1)[1]
    return [[html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
             for c in re.findall(r"<td[^>]*>(.*?)</td>", tr, re.S)]
            for tr in re.findall(r"<tr>(.*?)</tr>", body, re.S)]


def _json(folder: str, name: str) -> dict:
    with open(os.path.join(folder, name), encoding="utf-8") as fh:
        return json.load(fh)


def _trials(folder: str) -> list[dict]:
    with open(os.path.join(folder, "trials.csv"), encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _expected_figures(folder: str) -> list[str]:
    imp = _json(folder, "summary.json")["importance"]
    return (["tune-history", "tune-param-controller-gains-Q", "tune-param-controller-gains-K-0-"]
            + (["tune-importance"] if "values" in imp else []))


# ----------------------------------------------------------------------------- no browser


def test_report_of_a_study(study, tmp_path, capsys):
    out = str(tmp_path / "tune.html")
    assert main(["report", study, "--out", out]) == 0
    assert capsys.readouterr().out.strip() == out
    text = _read(out)
    figs = {f["id"]: f for f in _charts(text)}
    assert list(figs) == _expected_figures(study)
    # A few tables and inline SVG charts: no script, no plotly.js (4.8 MB).
    assert "<script" not in text and os.path.getsize(out) < 300e3
    # The history: every trial, the best so far, the line at 1; log y when the
    # objectives span more than a decade.
    rows = _trials(study)
    values = [float(r["objective"]) for r in rows]
    hist = figs["tune-history"]
    names = list(hist["series"]) + [r["name"] for r in hist["refs"]]
    assert "best so far" in names and "trial" in names
    assert any(n.startswith("1: every bound held") for n in names)
    assert [(r["axis"], r["value"]) for r in hist["refs"]] == [("y", 1.0)]
    drawn = sorted(x for name, t in hist["series"].items()
                   if name in ("trial", f"a run failed or stopped early ({FAILURE:g})")
                   for x in t["x"])
    assert drawn == sorted(int(r["number"]) for r in rows)
    best = hist["series"]["best so far"]
    assert best["kind"] == "line" and best["y"][-1] == pytest.approx(min(values))
    assert hist["ylog"] == (max(values) > 10 * min(values))
    # One scatter per parameter: the trials' values against their objectives.
    for p in PARAMS:
        fig = figs["tune-param-" + re.sub(r"[^0-9A-Za-z]", "-", p)]
        trial = fig["series"]["trial"]
        pts = sorted(zip(trial["x"], trial["y"]))
        want = sorted((float(r[p]), float(r["objective"])) for r in rows
                      if float(r["objective"]) < FAILURE)
        assert [x for pt in pts for x in pt] == pytest.approx([x for pt in want for x in pt])
        vals = [float(r[p]) for r in rows]
        assert fig["xlog"] == (max(vals) > 10 * min(vals))
    # The validation table: validation.json's numbers, as the page formats them.
    val = _json(study, "validation.json")
    cols = (val["tuning"], val["untuned_holdout"], val["holdout"])
    table = _table(text, "validation")
    assert table[0] == [val["objective"]] + [_g(c["objective"]) for c in cols] + ["", ""]
    for name, bound, _scale, unit in PAPER_BOUNDS[:6]:
        row = next(r for r in table if r[0] == f"worst {name} / bound")
        assert row == [row[0]] + [_g(c["ratios"][name]) for c in cols] + [
            f"{bound:g} {unit}", "yes" if val["bounds_held"][name] else "no"]
    assert "tuned, held-out seed 1" in text and "untuned, held-out seed 1" in text
    # The trials, best first.
    trials = _table(text, "trials")
    assert [int(r[0]) for r in trials] == [int(r["number"]) for r in
                                           sorted(rows, key=lambda r: float(r["objective"]))]
    assert trials[0][2] == _g(min(values))
    # Offline: no script, stylesheet or image from a network.
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", text, flags=re.I):
        assert not re.search(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", tag, re.I), tag
    assert "No validation.json" not in text


def test_tune_html_flag(study, tmp_path, capsys):
    """``omms tune --html``: rerunning the finished study runs no trial, and writes the page."""
    folder = _copy(study, tmp_path)
    assert main([*STUDY, "--out", folder, "--html"]) == 0
    cap = capsys.readouterr()
    path = os.path.join(folder, "report.html")
    assert f"omms: report: {path}" in cap.err.splitlines()
    assert cap.out.strip() == os.path.join(folder, "best.toml")
    assert [f["id"] for f in _charts(_read(path))] == _expected_figures(folder)


def test_study_without_trials_csv_is_one_line(study, tmp_path, capsys):
    bad = str(tmp_path / "killed")
    os.makedirs(bad)
    shutil.copy(os.path.join(study, "tune.toml"), bad)
    assert main(["report", bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: RUN_DIR: {bad} "), err
    assert "trials.csv" in err[0]


@pytest.mark.parametrize("gone", ["validation", "summary"])
def test_missing_optional_files_are_said(gone, study, tmp_path):
    """No validation.json (--holdout 0, or a study that did not finish), a skipped
    importance, or no summary.json at all; and failed trials (a run failed: 1000; an
    optuna FAIL: no objective) drawn apart."""
    folder = _copy(study, tmp_path)
    os.remove(os.path.join(folder, "validation.json"))
    if gone == "summary":
        os.remove(os.path.join(folder, "summary.json"))
    else:
        summary = _json(folder, "summary.json")
        summary["importance"] = {"note": "skipped: 4 complete trials, fewer than 5"}
        with open(os.path.join(folder, "summary.json"), "w", encoding="utf-8") as fh:
            json.dump(summary, fh)
    rows = _trials(folder)
    rows[1]["objective"] = repr(FAILURE)
    rows[2].update(state="FAIL", objective="")
    with open(os.path.join(folder, "trials.csv"), "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    text = _read(write_report([folder], os.path.join(folder, "page.html")))
    assert "No validation.json in this folder" in text
    if gone == "summary":
        assert "No summary.json in this folder" in text
        assert "Importance: no summary.json in this folder." in text
    else:
        assert "Importance: skipped: 4 complete trials, fewer than 5." in text
    figs = {f["id"]: f for f in _charts(text)}
    assert "tune-importance" not in figs
    hist = figs["tune-history"]["series"]
    failed = hist[f"a run failed or stopped early ({FAILURE:g})"]
    assert failed["x"] == [int(rows[1]["number"])] and failed["y"] == [FAILURE]
    assert failed["symbol"] == "x"
    lost = hist[f"no objective (trial FAIL), at {FAILURE:g}"]
    assert lost["x"] == [int(rows[2]["number"])] and lost["y"] == [FAILURE]
    # The trials table: the FAIL trial (no objective) last.
    trials = _table(text, "trials")
    assert trials[-1][:3] == [rows[2]["number"], "FAIL", "—"]


# ----------------------------------------------------------------------------- browser


def test_tune_page_in_chromium(driver, study):
    path = write_report([study], None)
    assert path == os.path.join(study, "report.html")
    page = _open(driver, path)
    _assert_no_errors(page["log"])
    want = _expected_figures(study)
    assert page["plots"] == len(want)
    traces = _traces_per_plot(driver)
    assert sorted(traces) == sorted(want)                  # every figure became a plot
    assert all(n > 0 for n in traces.values()), traces
    n = driver.execute_script("return document.querySelectorAll('svg.chart').length")
    assert n == len(want)
    assert driver.execute_script("return typeof Plotly") == "undefined"
    # The line at 1 is drawn at objective 1, log axis or not: where the browser put the
    # line, against where the axis (its range and box) puts 1.
    y_line, y_one = driver.execute_script(
        "var svg = document.getElementById('tune-history'), ax = svg.querySelector('g.axes');"
        "var line = svg.querySelector('line.ref'), d = ax.dataset;"
        "var u = d.ylog === '1' ? 0 : 1, lo = +d.ylo, hi = +d.yhi;"
        "var pt = svg.createSVGPoint(); pt.x = +d.px0;"
        "pt.y = +d.py0 + (u - lo) / (hi - lo) * (+d.py1 - +d.py0);"
        "var s = pt.matrixTransform(svg.getScreenCTM()), r = line.getBoundingClientRect();"
        "return [r.top + r.height / 2, s.y];")
    assert y_line == pytest.approx(y_one, abs=1.0)
    # A trial's point says which trial it is, and links to its row of the trials table.
    tip, href = driver.execute_script(
        "var p = document.querySelector('#tune-history g.series[data-name=trial] .pt');"
        "return [p.querySelector('title').textContent, p.parentNode.getAttribute('href')];")
    assert tip.startswith("trial ") and href.startswith("#trial-")
    assert driver.execute_script("return !!document.getElementById(arguments[0])", href[1:])
    # The validation table has a row per bound and the objective, saturation, chattering
    # and failed runs.
    rows = driver.execute_script("return document.querySelectorAll('table.validation tbody tr')"
                                 ".length")
    assert rows == 6 + 4
    _assert_no_errors(driver.get_log("browser"))
    _assert_offline(driver, path)
    print(f"tune page: {os.path.getsize(path)} bytes")
    _screenshot(driver, "report_tune.png", "history")
