"""Tests of the figure set (omms.figures.plotting, omms.figures): files and formats, figures returned
without writing, the bounds and expected values each figure draws for its claim, the
measured-against-true figures of a run with sensors, the top view's snapshots, envelope."""
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from matplotlib.figure import Figure

import omms
from omms import analysis
from omms.figures import plotting
from omms.analysis import steady
from omms.cli import main
from omms.config import ConfigError
from omms.figures import series
from omms.figures.motion import motion_figure, outline_box

EXPECTED = {
    "fig10-12_friction_disturbance", "fig13_tau", "fig14_mu", "fig15_u",
    "fig16_eta", "fig17_eo_begin", "fig18_eo_full", "fig19_Sv_begin",
    "fig20_ev_begin", "fig21_ev_full", "fig22_S_begin", "fig23_e_begin",
    "fig24_e_full", "fig25_theta", "fig26_wheel_speeds", "fig27_vE",
    "fig28_motion_begin", "fig29_motion_full",
}
SENSING = {"sensors_eo", "sensors_e", "observer_taud", "observer_fd"}


@pytest.fixture(scope="module")
def scenario():
    return omms.load("paper")


@pytest.fixture(scope="module")
def run3(scenario):
    """A 3 s run: shorter than the 10 s and 20 s "beginning" windows."""
    return omms.simulate(scenario, duration=3.0)


@pytest.fixture(scope="module")
def full(scenario):
    """The paper's whole path (231 s)."""
    return omms.simulate(scenario)


@pytest.fixture(scope="module")
def real():
    """30 s of the realistic loop: hardware sensors, the disturbance observer."""
    return omms.simulate(omms.load("realistic"), duration=30.0)


def _render(result, stem):
    """One time figure of ``result``, drawn as make_figures draws it."""
    spec = next(f for f in series.TIME_FIGURES + plotting.SENSOR_FIGURES if f.name == stem)
    return series.render(spec, series.Context.of(result))


def _axes(fig, gid):
    found = [a for a in fig.axes if a.get_gid() == gid]
    assert len(found) == 1, (gid, [a.get_gid() for a in fig.axes])
    return found[0]


def _with_gid(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


def _hlines(ax, gid):
    """The y values of the horizontal lines of role ``gid`` on ``ax``."""
    ys = []
    for a in _with_gid(ax, gid):
        if hasattr(a, "get_ydata"):
            y = np.asarray(a.get_ydata(), float)
            if y.size == 2 and y[0] == y[1]:
                ys.append(float(y[0]))
        elif hasattr(a, "get_segments"):
            ys += [float(s[0][1]) for s in a.get_segments() if s[0][1] == s[1][1]]
    return sorted(ys)


def _vlines(ax, gid):
    return sorted(float(a.get_xdata()[0]) for a in _with_gid(ax, gid)
                  if hasattr(a, "get_xdata"))


def _png_info(path):
    """(width, height, dpi) of a PNG: its IHDR, and its pHYs chunk (pixels per metre)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path.name
    assert data[12:16] == b"IHDR", path.name
    w, h = struct.unpack(">II", data[16:24])
    k = data.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", data[k + 4:k + 13])
    assert unit == 1 and ppm_x == ppm_y
    return w, h, ppm_x * 0.0254


def _check_folder(folder, names):
    assert names == [f"{s}.png" for s in plotting.FIGURE_STEMS if s in EXPECTED]
    for name in names:
        f = folder / name
        w, h, dpi = _png_info(f)
        assert dpi == pytest.approx(plotting.DPI, abs=0.01)
        assert w >= 7 * plotting.DPI and h >= 4 * plotting.DPI, (name, w, h)
        assert f.stat().st_size > 40_000, (name, f.stat().st_size)


@pytest.fixture(scope="module")
def figs3(run3):
    """The figures of the 3 s run, returned (drawn lazily: building them is cheap)."""
    return plotting.make_figures(run3)


# --------------------------------------------------------------------------- files


def test_make_figures_writes_every_figure(run3, figs3, tmp_path):
    import matplotlib.pyplot as plt
    open_before = set(plt.get_fignums())
    folder = tmp_path / "figs" / "nested"          # created by make_figures
    names = plotting.make_figures(run3, folder)
    _check_folder(folder, names)
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)
    assert set(plt.get_fignums()) == open_before   # no pyplot figure left open
    # the PNG is the figure at DPI dots per inch
    w, h, _ = _png_info(folder / "fig13_tau.png")
    assert (w, h) == tuple(round(plotting.DPI * x) for x in figs3["fig13_tau"].get_size_inches())


def test_make_figures_returns_figures_and_writes_nothing(run3, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    figs = plotting.make_figures(run3)
    assert set(figs) == EXPECTED                    # ideal sensors, known disturbance
    assert all(isinstance(f, Figure) for f in figs.values())
    # a returned figure is a normal one: it draws on its own canvas
    figs["fig15_u"].canvas.draw()
    assert figs["fig15_u"].canvas.get_width_height()[0] > 0
    assert list(tmp_path.iterdir()) == []


def test_short_run_every_format_and_resolution(scenario, tmp_path):
    short = omms.simulate(scenario, duration=0.5)  # shorter than even the 2 s window
    assert short.t[-1] < 2.0
    some = ("fig15_u", "fig26_wheel_speeds", "fig29_motion_full")
    names = plotting.make_figures(short, str(tmp_path), formats="png,svg,pdf", dpi=100,
                                  names=some)      # a str folder works too
    assert names == [f"{s}.{e}" for s in some for e in ("png", "svg", "pdf")]
    for stem in some:
        w, h, dpi = _png_info(tmp_path / f"{stem}.png")
        assert dpi == pytest.approx(100, abs=0.01) and w >= 700
        root = ET.parse(tmp_path / f"{stem}.svg").getroot()       # well-formed XML
        assert root.tag.endswith("svg")
        pdf = (tmp_path / f"{stem}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF-") and pdf.rstrip().endswith(b"%%EOF")
        assert b"CreationDate" not in pdf            # the same run, the same bytes
    # the bound a claim checks is in the vector file, found by its role
    assert 'id="bound' in (tmp_path / "fig15_u.svg").read_text()
    with pytest.raises(ConfigError, match="names: no figure named fig99"):
        plotting.make_figures(short, names=["fig99"])


def test_cli_figure_format(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "--duration", "0.3", "--quiet", "--out", str(out),
                 "--figure-format", "SVG"]) == 0
    files = sorted(p.name for p in (out / "figures").iterdir())
    assert files == sorted(f"{s}.svg" for s in EXPECTED)
    capsys.readouterr()
    assert main(["run", "--duration", "0.5", "--out", str(tmp_path / "x"),
                 "--figure-format", "png,gif"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: error: --figure-format: ")
    assert "'gif'" in err[0]
    assert not (tmp_path / "x").exists()            # refused before the run


def test_check_formats():
    assert plotting.check_formats("png, svg,png") == ("png", "svg")
    assert plotting.check_formats(["PDF"]) == ("pdf",)
    for bad in ("", ",", "jpeg", ["png", "tiff"]):
        with pytest.raises(ConfigError, match="formats"):
            plotting.check_formats(bad)


# --------------------------------------------------------------------------- claims drawn


def test_bounds_are_the_claims_values(real):
    cl = {c["id"]: c for c in analysis.claims(real)}
    fig = _render(real, "fig10-12_friction_disturbance")
    for k, cid in enumerate(("fd1_range", "fd2_range", "fd3_range")):
        v = cl[cid]["expected"]
        assert _hlines(_axes(fig, f"panel{k}"), "bound") == [-v, v]
        lo, hi = _axes(fig, f"detail{k}:excerpt").get_xlim()
        assert 0 < hi - lo <= 3.0 + 1e-9          # the switching, a few seconds of it
    for stem, cid in (("fig13_tau", "tau_range"), ("fig14_mu", "mu_range")):
        fig = _render(real, stem)
        v = cl[cid]["expected"]
        assert _hlines(_axes(fig, "panel0"), "bound") == [-v, v]
        assert _vlines(_axes(fig, "panel0"), "transient") == [analysis.TRANSIENT]
        tail = _axes(fig, "detail0:tail")
        assert tail.get_yscale() == "log" and _hlines(tail, "bound") == [v]
    assert cl["u_average_range"]["expected"] == 24.0
    assert cl["eta_average_range"]["expected"] == 0.2


def test_fig15_one_panel_per_channel_with_the_average(real):
    fig = _render(real, "fig15_u")
    nav = int(round(analysis.AVERAGE_WINDOW / real.scenario.sim.dt_control))
    for k in range(3):
        ax = _axes(fig, f"panel{k}")
        assert _hlines(ax, "bound") == [-24.0, 24.0]
        (avg,) = _with_gid(ax, "average")          # 3000 samples: drawn as they are
        want = analysis.moving_average(real[f"u{k + 1}"], nav)
        assert np.allclose(avg.get_ydata(), want)
        assert f"u_{k + 1}" in ax.get_ylabel()
        _axes(fig, f"detail{k}:excerpt")


def test_fig16_and_fig22_one_panel_per_unit(real):
    fig = _render(real, "fig16_eta")
    top, bottom = _axes(fig, "panel0"), _axes(fig, "panel1")
    assert "m/s" in top.get_ylabel() and "rad/s" in bottom.get_ylabel()
    assert _hlines(top, "bound") == [-0.2, 0.2] == _hlines(bottom, "bound")
    assert len(_with_gid(top, "average")) == 2 and len(_with_gid(bottom, "average")) == 1
    fig = _render(real, "fig22_S_begin")
    assert "m/s" in _axes(fig, "panel0").get_ylabel()
    assert "rad/s" in _axes(fig, "panel1").get_ylabel()
    for k in range(2):
        ax = _axes(fig, f"panel{k}")
        assert _vlines(ax, "paper") == [0.2] and _vlines(ax, "limit") == [0.5]


def test_fig25_deviation_at_the_claims_scale(real):
    fig = _render(real, "fig25_theta")
    dev = _axes(fig, "panel1")
    assert _hlines(dev, "tolerance") == [-series.THETA_TOLERANCE_DEG, series.THETA_TOLERANCE_DEG]
    assert _vlines(dev, "claim_start") == [12.0]
    lo, hi = dev.get_ylim()
    late = real.t >= 12.0
    worst = max(np.abs(np.degrees(real[f"theta{i + 1}"][late]) - th).max()
                for i, th in enumerate(real.scenario.controller.gains.theta_d_deg))
    assert hi >= worst and hi <= max(1.5, 1.3 * worst)   # a 0.1 deg deviation is visible
    # the traces are theta - theta_d in deg, not theta
    line = next(a for a in dev.get_lines() if a.get_label() == r"$\theta_1 - \theta_{1d}$")
    assert np.allclose(line.get_ydata(), np.degrees(real["theta1"]) - 45.0)
    top = _axes(fig, "panel0")
    assert _hlines(top, "desired") == sorted(real.scenario.controller.gains.theta_d_deg)


def test_fig27_band_of_ten_percent(real):
    fig = _render(real, "fig27_vE")
    ax = _axes(fig, "panel0")
    v = real.scenario.path.speed
    assert _hlines(ax, "tolerance") == pytest.approx([0.9 * v, 1.1 * v])
    assert _hlines(ax, "expected") == [v]
    assert _vlines(ax, "claim_start") == [5.0]


def test_tolerances_are_the_claims(real):
    """The figures' tolerances that the claim dicts do not carry agree with their notes."""
    cl = {c["id"]: c for c in analysis.claims(real)}
    assert f"<= {series.THETA_TOLERANCE_DEG:g} deg" in cl["theta_after_12s"]["note"]
    assert f"after {series.THETA_FROM_S:g} s" in cl["theta_after_12s"]["note"]
    assert f"+-{series.VE_TOLERANCE:.0%}".replace("%", " %") in cl["vE_after_5s"]["note"]
    assert f"from {series.VE_FROM_S:g} s" in cl["vE_after_5s"]["note"]


def test_fig26_expected_speeds_per_segment_and_junctions(full):
    fig = _render(full, "fig26_wheel_speeds")
    kinds = steady.segment_kinds(full.scenario)
    junctions = full.scenario.path_model.junctions / full.scenario.path.speed
    for i in range(3):
        ax = _axes(fig, f"panel{i}")
        (exp,) = _with_gid(ax, "expected")
        x, y = np.asarray(exp.get_xdata()), np.asarray(exp.get_ydata())
        drawn = {(x[2 * k], x[2 * k + 1]): y[2 * k] for k in range(x.size // 2)}
        end = full.t[-1]                          # the line stops at the run's end
        want = {(a, min(b, end)): kind.expected[i] for kind in kinds for a, b in kind.spans}
        assert drawn == pytest.approx(want)       # each segment at its kind's closed form
        assert set(np.round(y, 12)) == {round(k.expected[i], 12) for k in kinds}
        (paper,) = _with_gid(ax, "paper")       # the paper's own path: its printed values
        assert set(paper.get_ydata()) == {analysis.PAPER_WHEEL_SPEEDS[k.key][i] for k in kinds}
        assert _vlines(ax, "junction") == pytest.approx(list(junctions[1:-1]))
        assert _with_gid(ax, "window")            # where the claims average


def test_fig26_without_the_papers_values_off_its_path():
    fast = omms.simulate(omms.load("paper", ["path.speed=0.1"]), duration=12.0)
    fig = _render(fast, "fig26_wheel_speeds")
    ax = _axes(fig, "panel1")
    assert not _with_gid(ax, "paper")
    (exp,) = _with_gid(ax, "expected")
    want = {round(k.expected[1], 12) for k in steady.segment_kinds(fast.scenario)}
    assert set(np.round(exp.get_ydata(), 12)) == want    # the 12 s reach both kinds
    assert _vlines(ax, "junction") == pytest.approx([3.0, 7.71238898, 10.71238898])


# --------------------------------------------------------------------------- sensors


def test_sensor_and_observer_figures_of_a_realistic_run(real, figs3):
    figs = plotting.make_figures(real)
    assert set(figs) == EXPECTED | SENSING
    assert not SENSING & set(figs3)                  # ideal sensors, known f_d
    fig = figs["sensors_eo"]
    for k, i in enumerate((1, 2, 3)):
        ax = _axes(fig, f"panel{k}")
        scale = 1e3 if i < 3 else 180 / np.pi
        lines = {a.get_label(): a for a in ax.get_lines()}
        true, meas = lines[f"$e_{i}$ true"], lines[f"$e_{i}$ measured"]
        assert np.allclose(true.get_ydata(), real[f"e{i}"] * scale)
        assert np.allclose(meas.get_ydata(), real[f"e{i}_meas"] * scale)
        (diff,) = _axes(fig, f"detail{k}:difference").get_lines()
        d = (real[f"e{i}_meas"] - real[f"e{i}"]) * scale
        assert np.allclose(diff.get_ydata(), d) and np.abs(d).max() > 0
    fig = figs["observer_fd"]
    lines = {a.get_label(): a for a in _axes(fig, "panel0").get_lines()}
    assert np.allclose(lines["$f_{d1}$ used (estimate)"].get_ydata(), real["fd_hat1"])
    assert np.allclose(lines["$f_{d1}$ true"].get_ydata(), real["fd1"])


# --------------------------------------------------------------------------- top views


def _robot_boxes(ax):
    """Each drawn robot's bounding box, from the figure's own artists."""
    (plat,) = _with_gid(ax, "platforms")
    (wheels,) = _with_gid(ax, "wheels")
    (arms,) = _with_gid(ax, "arms")
    tris = [p.vertices[:3] for p in plat.get_paths()]
    wsegs, asegs = wheels.get_segments(), arms.get_segments()
    assert len(wsegs) == 3 * len(tris) and len(asegs) == len(tris)
    boxes = []
    for k, tri in enumerate(tris):
        pts = np.vstack([tri, *wsegs[3 * k:3 * k + 3], asegs[k]])
        boxes.append(np.r_[pts.min(axis=0), pts.max(axis=0)])
    return np.array(boxes)


def test_fig29_snapshots_do_not_overlap(full):
    fig = motion_figure(full, "Fig. 29", None)
    boxes = _robot_boxes(fig.axes[0])
    assert 6 <= len(boxes) <= 12
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            p, q = boxes[a], boxes[b]
            apart = p[2] <= q[0] or q[2] <= p[0] or p[3] <= q[1] or q[3] <= p[1]
            assert apart, (a, b, p, q)
    rows = plotting.snapshot_rows(full)
    assert rows[0] == 0 and rows[-1] == full.t.size - 1        # the start and the end
    pl, arm = full.scenario.robot.platform, full.scenario.robot.arm
    first = plotting.robot_outline(full["X_C"][0], full["Y_C"][0], full["Phi_C"][0],
                                   [full[f"theta{i}"][0] for i in (1, 2, 3)], L=pl.L, r=pl.r,
                                   links=(arm.L1, arm.L2, arm.L3))
    assert np.allclose(boxes[0], outline_box(first))


def test_fig28_end_effector_above_the_reference(run3):
    fig = motion_figure(run3, "Fig. 28", 20.0, "ends")
    ax = fig.axes[0]
    (ref,) = _with_gid(ax, "reference")
    (e,) = _with_gid(ax, "trace_E")
    assert e.get_zorder() > ref.get_zorder()
    assert e.get_linewidth() < ref.get_linewidth()   # the wide reference shows round it
    assert len(_robot_boxes(ax)) == 2                 # the window's first and last instant


# --------------------------------------------------------------------------- compare


def test_overlays_log_errors_and_a_panel_per_run(run3, scenario):
    other = omms.simulate(omms.load("paper_unknown"), duration=3.0)
    figs = plotting.overlay_figures([run3, other])
    assert set(figs) == {o.filename[:-4] for o in plotting.OVERLAYS}
    eo = figs["compare_eo"]
    assert len(eo.axes) == 3 and all(a.get_yscale() == "log" for a in eo.axes)
    (small,) = [ln for ln in eo.axes[0].get_lines() if ln.get_label() == "paper"]
    assert np.nanmax(small.get_ydata()) == pytest.approx(np.abs(run3["e1"]).max() * 1e3)
    u = figs["compare_u"]
    assert len(u.axes) == 6                          # 3 signals x 2 runs
    assert {a.get_title() for a in u.axes} >= {"paper", "paper_unknown"}


# --------------------------------------------------------------------------- envelope


def test_envelope_keeps_global_extremes():
    rng = np.random.default_rng(1)
    n = 23_001
    t = np.arange(n) * 0.01
    y = np.sin(t) + rng.choice([-1.0, 1.0], n) * rng.random(n)   # chattering
    y[12_345] = 7.5                                                # lone spikes
    y[20_000] = -6.25
    t_lo, y_lo, t_hi, y_hi = plotting.envelope(t, y, max_points=4000)
    assert y_lo.size + y_hi.size <= 4000
    assert y_lo.min() == y.min() and y_hi.max() == y.max()
    assert np.all(y_lo <= y_hi)
    assert np.all(np.diff(t_lo) > 0) and np.all(np.diff(t_hi) > 0)
    # every returned point is a real sample at its own time
    assert np.array_equal(np.interp(t_lo, t, y), y_lo)
    assert np.array_equal(np.interp(t_hi, t, y), y_hi)


def test_envelope_short_trace_and_nan():
    t = np.linspace(0.0, 1.0, 50)
    y = np.cos(t)
    t_lo, y_lo, t_hi, y_hi = plotting.envelope(t, y, max_points=100)
    assert np.array_equal(y_lo, y) and np.array_equal(t_hi, t)
    y = np.arange(10_000, dtype=float)
    y[5_000:5_200] = np.nan
    _, y_lo, _, y_hi = plotting.envelope(np.arange(y.size), y, max_points=200)
    assert np.nanmin(y_lo) == 0.0 and np.nanmax(y_hi) == 9_999.0


def test_robot_outline_matches_end_effector(run3):
    sc = run3.scenario
    pl, a = sc.robot.platform, sc.robot.arm
    for k in (0, len(run3.t) - 1):
        th = [run3[f"theta{i}"][k] for i in (1, 2, 3)]
        platform, wheels, arm = plotting.robot_outline(
            run3["X_C"][k], run3["Y_C"][k], run3["Phi_C"][k], th, L=pl.L, r=pl.r,
            links=(a.L1, a.L2, a.L3))
        assert np.allclose(arm[-1], [run3["X_E"][k], run3["Y_E"][k]], atol=1e-9)
        assert np.allclose(np.hypot(*(platform - arm[0]).T), pl.L)
        assert np.allclose(np.hypot(*(wheels[:, 1] - wheels[:, 0]).T), 2 * pl.r)
