"""One declaration of Figs. 10-27 (omms.figures.spec), drawn by both renderers: the PNGs
(omms.figures.series, matplotlib) and the HTML report (omms.html.plots, plotly).

Without a browser: both renderers enumerate the same figures, and draw, panel by panel,
the same guides (bounds, expected values, tolerances, the instants a claim starts,
junctions; their values, extents and colours) and the same averages. In a headless
Chromium (as tests/test_html_report.py opens its pages): the run page's Fig. 15 and
Fig. 13 show the bound lines and averages the spec declares, where the axes put those
values. And the pages escape what a folder holds.
"""
from __future__ import annotations

import base64
import json
import os
import re

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_hex
from matplotlib.lines import Line2D

import omms
import omms.html
from omms import analysis
from omms import scenario as sc
from omms.figures import build, sensing, series, spec
from omms.figures.plotting import FIGURE_STEMS, make_figures
from omms.html import plots, write_report
from omms.io.runio import load_run
from omms.report import write_run
# The browser fixture, the two short runs and the helpers of the other report pages.
from test_html_report import RUN_PLOTS, _assert_no_errors, _open, driver, runs  # noqa: F401

#: The roles of the guides (omms.figures.guides), as the PNG's gids and the page's names.
ROLES = {"bound", "expected", "paper", "tolerance", "transient", "limit", "settle",
         "desired", "claim_start", "junction", "window"}


def _r(values) -> tuple:
    return tuple(round(float(v), 9) for v in values)


def _array(a) -> np.ndarray:
    """A plotly array: a list, or a base64 typed array."""
    if isinstance(a, dict):
        return np.frombuffer(base64.b64decode(a["bdata"]), a["dtype"])
    return np.asarray(a, float)


def _png_guides(ax) -> list:
    """(role, xs, ys, colour) of every guide line of a matplotlib axes (a horizontal
    line's x in axes units, 0 to 1; a vertical one's y)."""
    out = []
    for a in ax.get_children():
        if a.get_gid() not in ROLES:
            continue
        if isinstance(a, Line2D):
            out.append((a.get_gid(), _r(a.get_xdata()), _r(a.get_ydata()), to_hex(a.get_color())))
        elif isinstance(a, LineCollection):
            c = to_hex(a.get_colors()[0])
            out += [(a.get_gid(), _r(s[:, 0]), _r(s[:, 1]), c) for s in a.get_segments()]
    return sorted(out)


def _html_guides(fig: dict, y: str) -> list:
    """The same of subplot ``y`` ("y", "y2", ...) of a plotly figure: its line shapes
    (a shape across the subplot has domain units, 0 to 1) and its step traces."""
    out = [(s["name"], _r([s["x0"], s["x1"]]), _r([s["y0"], s["y1"]]), s["line"]["color"])
           for s in fig["layout"]["shapes"]
           if s["type"] == "line" and s["name"] in ROLES and s["yref"] in (y, f"{y} domain")]
    out += [(t["meta"], _r(t["x"]), _r(t["y"]), t["line"]["color"]) for t in fig["data"]
            if t.get("meta") in ROLES and t.get("yaxis") == y]
    return sorted(out)


def _averages(fig: dict, y: str) -> list[np.ndarray]:
    return [_array(t["y"]) for t in fig["data"] if t.get("meta") == "average"
            and t.get("yaxis") == y]


@pytest.fixture(scope="module")
def real():
    """30 s of the realistic loop: every figure applies (sensors, observer), every claim
    with a bound is assessed."""
    return omms.simulate(omms.load("realistic"), duration=30.0)


def test_one_declaration_of_the_figures():
    """The PNGs and the page take their figures from omms.figures.spec; the page has no
    table of its own."""
    assert series.TIME_FIGURES is spec.TIME_FIGURES and build.TIME_FIGURES is spec.TIME_FIGURES
    figures = spec.TIME_FIGURES + sensing.SENSOR_FIGURES
    assert omms.html.PLOTS == figures
    assert all(a is b for a, b in zip(plots.FIGURES, figures))
    # The same figures under the PNGs' names (the top views apart) and the page's ids.
    assert [f.name for f in figures] == [s for s in FIGURE_STEMS
                                         if s not in {m[0] for m in build.MOTION_FIGURES}]
    assert [plots.figure_id(f) for f in spec.TIME_FIGURES] == RUN_PLOTS[:-1]
    assert [plots.figure_id(f) for f in sensing.SENSOR_FIGURES] == [
        "plot-sensors_eo", "plot-sensors_e", "plot-observer_taud", "plot-observer_fd"]
    # No second declaration in omms.html: no Panel, Plot or Signal of its own.
    for name in ("page", "plots", "run", "runs", "batch", "compare", "tune", "readers"):
        mod = __import__(f"omms.html.{name}", fromlist=["_"])
        own = [v.__name__ for v in vars(mod).values() if isinstance(v, type)
               and v.__module__ == mod.__name__ and v.__name__ in ("Panel", "Plot", "Signal",
                                                                   "Trace")]
        assert not own, (name, own)


def test_the_page_draws_the_guides_and_averages_of_the_pngs(real):
    """Figure by figure, panel by panel (and each panel's detail axes): the page's guide
    lines are the PNG's, with the same values, extents and colours, and its averages are
    the PNG's curves."""
    ctx = spec.Context.of(real, analysis.claims(real))
    figures = plots.figures_of(real)
    assert [f.name for f in figures] == [s for s in make_figures(real)
                                         if s not in {m[0] for m in build.MOTION_FIGURES}]
    seen = set()
    for fig in figures:
        png = series.render(fig, ctx)
        page = plots.run_figure(fig, ctx, plots.MAX_POINTS)
        assert page["id"] == plots.figure_id(fig)
        n = len(fig.panels)
        details = [k for k, p in enumerate(fig.panels) if p.detail is not None]
        for k, panel in enumerate(fig.panels):
            ax = next(a for a in png.axes if a.get_gid() == f"panel{k}")
            y = "y" if k == 0 else f"y{k + 1}"
            want = _png_guides(ax)
            assert _html_guides(page, y) == want, (fig.name, k)
            seen |= {g[0] for g in want}
            png_avg = [a for a in ax.get_lines() if a.get_gid() == "average"]
            html_avg = _averages(page, y)
            assert len(html_avg) == len(png_avg) == (len(panel.traces) if panel.average else 0)
            for a, b in zip(png_avg, html_avg):
                assert np.allclose(a.get_ydata(), b, rtol=1e-6, atol=1e-6), fig.name
            if panel.ylim is not None:
                assert page["layout"][f"yaxis{k + 1 if k else ''}"]["range"] == \
                    pytest.approx(ax.get_ylim())
            if panel.detail is not None:
                dax = next(a for a in png.axes if (a.get_gid() or "").startswith(f"detail{k}:"))
                d = f"y{n + 1 + details.index(k)}"
                assert _html_guides(page, d) == _png_guides(dax), (fig.name, "detail", k)
                assert (page["layout"][f"yaxis{d[1:]}"].get("type") == "log") == \
                    (dax.get_yscale() == "log")
    # Every kind of guide was compared somewhere.
    assert {"bound", "expected", "paper", "tolerance", "transient", "limit", "settle",
            "desired", "claim_start", "junction"} <= seen


# ----------------------------------------------------------------------------- browser


def _figure_in_browser(driver, plot_id: str) -> dict:
    """A drawn plotly figure: its shapes (name, refs, values) with the y pixel of their
    drawn path and the y pixel the axes give their value; its traces (role, axes, y)."""
    return driver.execute_script("""
        var gd = document.getElementById(arguments[0]), fl = gd._fullLayout;
        var drawn = {};
        gd.querySelectorAll('.shapelayer path[data-index]').forEach(function(p){
          drawn[p.getAttribute('data-index')] = p.getAttribute('d'); });
        var shapes = fl.shapes.map(function(s, i){
          var out = {name: s.name, type: s.type, xref: s.xref, yref: s.yref, x0: s.x0,
                     x1: s.x1, y0: s.y0, y1: s.y1, path: drawn[String(i)] || null};
          if (s.type === 'line' && !/domain/.test(s.yref)) {
            var ya = fl[s.yref.replace('y', 'yaxis')];
            out.want = ya._offset + ya.l2p(ya.d2l(s.y0));
          }
          return out; });
        var lines = {};
        gd.querySelectorAll('.scatterlayer .trace').forEach(function(g){
          var p = g.querySelector('path.js-line');
          lines[g.__data__[0].trace.index] = p ? p.getAttribute('d').length : 0; });
        var traces = gd._fullData.map(function(t){
          return {meta: t.meta, yaxis: t.yaxis, visible: t.visible, name: t.name,
                  x: Array.from(t.x || []), y: Array.from(t.y || []),
                  drawn: lines[t.index] || 0}; });
        var types = {};
        Object.keys(fl).filter(function(k){ return /^yaxis\\d*$/.test(k); }).forEach(
          function(k){ types[k] = fl[k].type; });
        return {shapes: shapes, traces: traces, types: types};""", plot_id)


def _check_bounds(fig: dict, yref: str, values: list[float]) -> None:
    """Subplot ``yref`` has a bound line at each of ``values``, drawn where its axis puts
    the value (within a pixel)."""
    bounds = [s for s in fig["shapes"] if s["name"] == "bound" and s["yref"] == yref]
    assert sorted(s["y0"] for s in bounds) == pytest.approx(sorted(values)), yref
    for s in bounds:
        assert s["y0"] == s["y1"] and s["path"], s
        y_drawn = float(re.findall(r"-?\d+(?:\.\d+)?", s["path"])[1])
        assert y_drawn == pytest.approx(s["want"], abs=1.0), s


@pytest.mark.browser
@pytest.mark.slow
def test_fig15_and_fig13_show_the_specs_bounds_and_averages(driver, runs):
    path = write_report([runs["paper"]], os.path.join(runs["paper"], "spec.html"))
    page = _open(driver, path)
    _assert_no_errors(page["log"])
    result = load_run(runs["paper"])
    with open(os.path.join(runs["paper"], "summary.json")) as fh:
        ctx = spec.Context.of(result, json.load(fh)["claims"])
    fig15 = next(f for f in spec.TIME_FIGURES if f.key == "fig15")
    drawn = _figure_in_browser(driver, "plot-fig15")
    nav = ctx.nav
    for k, panel in enumerate(fig15.panels):
        y = "y" if k == 0 else f"y{k + 1}"
        levels = [g for g in spec.panel_guides(ctx, panel) if g.role == "bound"]
        want = [v for g in levels for v in (g.y, -g.y)]
        assert want == [24.0, -24.0]                     # the claim's +-24 V
        _check_bounds(drawn, y, want)
        _check_bounds(drawn, f"y{len(fig15.panels) + 1 + k}", want)   # the excerpt's too
        marks = [s["x0"] for s in drawn["shapes"] if s["name"] == "transient"
                 and s["yref"] == f"{y} domain"]
        assert marks == [analysis.TRANSIENT]
        # The 1 s average of u_k, drawn, its values the claim's moving average.
        (avg,) = [t for t in drawn["traces"] if t["meta"] == "average" and t["yaxis"] == y]
        assert avg["visible"] is True and avg["drawn"] > 100 and "average" in avg["name"]
        full = analysis.moving_average(result[panel.traces[0].column], nav)
        rows = np.rint(np.asarray(avg["x"]) / result.scenario.sim.dt_control).astype(int)
        assert np.allclose(avg["y"], full[rows], rtol=1e-5, atol=1e-5)
    # Fig. 13: +-tau_range on the torques, |tau| after the transient on a log axis with
    # the bound once.
    fig13 = next(f for f in spec.TIME_FIGURES if f.key == "fig13")
    drawn = _figure_in_browser(driver, "plot-fig13")
    v = ctx.expected("tau_range")
    assert [g.y for g in spec.panel_guides(ctx, fig13.panels[0]) if g.role == "bound"] == [v]
    _check_bounds(drawn, "y", [v, -v])
    assert drawn["types"]["yaxis2"] == "log"
    _check_bounds(drawn, "y2", [v])
    assert not [t for t in drawn["traces"] if t["meta"] == "average"]   # none declared
    _assert_no_errors(driver.get_log("browser"))


# ----------------------------------------------------------------------------- escaping


def test_what_a_folder_holds_is_escaped(tmp_path):
    """A scenario's name and description reach the page as text: in the header, the
    tables, the resolved TOML and the figures' data, never as markup or an end of a
    script."""
    payload = "</script><img src=x onerror=alert(1)>"
    folder = str(tmp_path / "run")
    write_run(sc.load("paper", ['name="p<b>&x"', f'description="{payload}"',
                                "sim.duration=1"]), folder, figures=False)
    text = open(write_report([folder], None), encoding="utf-8").read()
    assert payload not in text and "<b>&x" not in text
    assert "&lt;/script&gt;&lt;img src=x onerror=alert(1)&gt;" in text
    assert "omms run &#39;p&lt;b&gt;&amp;x&#39;" in text
    blob = text[text.index('id="omms-figures">') + len('id="omms-figures">'):]
    blob = blob[:blob.index("</script>")]
    assert [f["id"] for f in json.loads(blob)] == RUN_PLOTS
