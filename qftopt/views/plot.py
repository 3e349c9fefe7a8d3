"""Figures of a QFT design (matplotlib, Agg backend): Nichols chart with bounds, closed-loop
families against the spec bounds, and step responses of the family.

Every function returns the :class:`matplotlib.figure.Figure` (and the data it drew, for
tests); :func:`render` draws it once per format (PNG, SVG) to bytes, :func:`write_figure`
writes those bytes through :func:`qftopt.common.output.write_text` and :func:`save` does both.

The figures have fixed margins and gaps in inches (:func:`fixed_layout`) rather than
``tight_layout`` and ``bbox_inches="tight"``: both measure every text's extent in an extra
layout pass, the latter once more per saved format; on the report of ``specs/paper.yaml``
that was about 40 % of the time of drawing a figure. So each format is drawn exactly once.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from qftopt.views.bounds import Bounds  # noqa: E402
from qftopt.common.output import write_text  # noqa: E402
from qftopt.evaluate.response import allowed_db, bound_response, db, frequency_response  # noqa: E402
from qftopt.kinds import kind_of  # noqa: E402
from qftopt.spec.format import Spec, log_grid  # noqa: E402
from qftopt.views.settings import ViewSettings, nichols_phase, nominal_loop, resolve  # noqa: E402
from qftopt.views.text import scaled_unit  # noqa: E402

# Titles at the top of their axes (``axes.titley`` 1.0, matplotlib's own place for them when no
# tick labels sit on top): left automatic, matplotlib measures every tick label of the axes at
# each draw to decide it.
# ``svg.hashsalt`` fixed: the SVG's element ids are then the same for the same figure.
plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 100,
                     "axes.titley": 1.0, "svg.hashsalt": "qftopt"})

_METADATA = {"svg": {"Date": None}}
"""Per format, metadata left out so that the same figure gives the same bytes (no time stamp)."""


def _colors(n: int) -> list:
    cmap = plt.get_cmap("viridis" if n > 10 else "tab10")
    return [cmap(i / max(n - 1, 1)) if n > 10 else cmap(i) for i in range(n)]


FILE_DPI = 110
"""Resolution of the PNG files (and of the report's embedded copies of them), dots per inch."""

FORMATS = ("png", "svg")
"""The formats :func:`save` writes."""


def fixed_layout(fig, left: float, right: float, bottom: float, top: float, wspace: float = 0.0,
                 hspace: float = 0.0) -> None:
    """Place the subplot grid with margins and gaps given in inches (``subplots_adjust`` takes
    fractions of the figure and of the mean axes size), and drop any layout engine so that
    saving draws the figure once."""
    w, h = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    axw = (w - left - right - wspace * (cols - 1)) / cols
    axh = (h - bottom - top - hspace * (rows - 1)) / rows
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=wspace / axw, hspace=hspace / axh)
    fig.set_layout_engine(None)


def render(fig, formats=FORMATS, dpi: float = FILE_DPI) -> dict:
    """The figure drawn once per format, as bytes (format → bytes); the figure is closed."""
    out = {}
    for ext in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=dpi, metadata=_METADATA.get(ext))
        out[ext] = buf.getvalue()
    plt.close(fig)
    return out


def write_figure(data: dict, base: str, protect=()) -> list:
    """Write rendered bytes (format → bytes, from :func:`render`) as ``base.<format>``
    atomically; return the paths."""
    return [write_text(f"{base}.{ext}", blob, protect) for ext, blob in data.items()]


def save(fig, base: str, protect=()) -> list:
    """Write ``base.png`` and ``base.svg`` atomically; return the paths."""
    return write_figure(render(fig), base, protect)


def figure_bytes(fig, fmt: str = "png", dpi: float = 90) -> bytes:
    """The figure rendered to bytes (for embedding); the figure stays open."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, metadata=_METADATA.get(fmt))
    return buf.getvalue()


def phase_window(marker_phases) -> tuple:
    """The Nichols chart's phase axis, degrees: [−360, 0] widened in steps of 45° to hold every
    design-frequency marker (a delayed loop's phase falls below −360°)."""
    ph = np.asarray(marker_phases, dtype=float)
    ph = ph[np.isfinite(ph)]
    lo = min(-360.0, 45.0 * np.floor((ph.min() - 10.0) / 45.0)) if len(ph) else -360.0
    hi = max(0.0, 45.0 * np.ceil((ph.max() + 10.0) / 45.0)) if len(ph) else 0.0
    return float(lo), float(hi)


def nichols(spec: Spec, design: dict, bounds: Bounds, title: str = "",
            settings: ViewSettings | None = None):
    """Nichols chart: intersection bounds B(ω), the nominal loop, design-frequency markers.

    The phase axis holds every marker (:func:`phase_window`); the bounds, periodic in phase
    with 360°, are drawn on every period the axis shows.

    Returns
    -------
    fig, data : Figure, dict
        ``data``: ``phase_deg``, ``mag_db`` of the loop curve, ``markers`` (ω, phase, dB) and
        ``phase_window`` (degrees).
    """
    st = resolve(spec, settings)
    mags = np.linspace(st.magnitude_range_db[0], st.magnitude_range_db[1], 481)
    if spec.measured:  # the nominal loop where it is measured
        w = spec.measured_omega()
    else:
        w = log_grid(min(0.1, bounds.omega[0] / 2), max(1000.0, bounds.omega[-1] * 2), 100)
    loop = nominal_loop(spec, spec.validate_design(design), st, w)
    ph, mg = nichols_phase(loop), db(loop)
    lm = nominal_loop(spec, spec.validate_design(design), st, bounds.omega)
    mph = np.interp(np.log(bounds.omega), np.log(w), ph)
    lo, hi = phase_window(mph)
    fig, ax = plt.subplots(figsize=(9, 6.5))
    colors = _colors(len(bounds.omega))
    periods = range(int(np.floor(lo / 360.0)) + 1, int(np.ceil(hi / 360.0)) + 1)  # bounds on (-360, 0] + 360 k
    band = FORBIDDEN_BAND * (st.magnitude_range_db[1] - st.magnitude_range_db[0])
    window = (lo, hi) + tuple(st.magnitude_range_db)
    rows = int(np.ceil((len(bounds.omega) + 1) / 2))  # the legend's rows (two columns), lower left
    placed = [(0.0, 0.0, 0.46, 0.045 * rows + 0.03)]  # boxes (axes fraction) the labels keep clear of
    labels = []
    for b, c in zip(bounds.intersection, colors):
        dist = b.distance_db(mags)
        if np.all(dist > 0):
            continue
        for k in periods:
            cs = ax.contour(b.phase_deg + 360.0 * k, mags, dist.T, levels=[0.0], colors=[c], linewidths=1.6)
            # a strip along the bound on its forbidden side: each bound shows which side it forbids
            ax.contourf(b.phase_deg + 360.0 * k, mags, dist.T, levels=[-band, 0.0], colors=[c], alpha=0.3)
            if k == 0 or len(periods) == 1:
                label = _place_label(cs, f"B({b.omega:g})", window, placed)
                if label is not None:
                    ax.text(label[0], label[1], label[2], color=c, fontsize=8, ha="center", va="center", zorder=5,
                            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})
                    labels.append(label)
    ax.fill_between([], [], color="0.5", alpha=0.3, label="forbidden side of each bound (strip)")
    ax.plot(ph, mg, "k-", lw=1.8, label="nominal loop $L_{0}(j\\omega)$")
    markers = []
    for om, p, m, c in zip(bounds.omega, mph, db(lm), colors):
        ax.plot(p, m, "o", ms=7, color=c, mec="k", label=f"ω = {om:g} rad/s")
        markers.append((float(om), float(p), float(m)))
    ax.set_xlim(lo, hi)
    ax.set_ylim(*st.magnitude_range_db)
    ax.set_xticks(np.arange(lo, hi + 1, 45 if hi - lo <= 720 else 90))
    ax.set_xlabel("open-loop phase ∠L₀(jω) (deg)")
    ax.set_ylabel("open-loop magnitude |L₀(jω)| (dB)")
    ax.set_title(title or "QFT bounds B(ω) and nominal loop (shaded: forbidden side)")
    ax.legend(loc="lower left", fontsize=8, ncol=2)
    fixed_layout(fig, left=0.8, right=0.2, bottom=0.6, top=0.4)
    return fig, {"phase_deg": ph, "mag_db": mg, "omega": w, "markers": markers, "phase_window": (lo, hi),
                 "labels": labels, "forbidden_band_db": band}


FORBIDDEN_BAND = 0.03
"""Width of a bound's forbidden-side strip on the Nichols chart, as a fraction of its magnitude axis."""

LABEL_POINTS = (0.62 * 8, 13.0)
"""A bound label's size per character (width) and its height, points (8-point text in its box)."""


def _place_label(cs, text: str, window: tuple, placed: list):
    """Where a bound's label goes: the point of its contour ``cs`` farthest from the boxes already
    ``placed`` (axes fractions, updated), as ``(phase, dB, text)``; ``None`` if the bound is not
    in the ``window`` (phase lo, hi, dB lo, hi).

    The label's box is estimated from its characters and the chart's axes (8 × 5.5 in), no text
    is measured; the boxes of two labels overlap unless their centres are half their widths (or
    heights) apart, which the choice keeps whenever the contour leaves room."""
    lo, hi, mlo, mhi = window
    verts = np.concatenate([p.vertices for p in cs.get_paths() if len(p.vertices)] or [np.zeros((0, 2))])
    if not len(verts):
        return None
    u, v = (verts[:, 0] - lo) / (hi - lo), (verts[:, 1] - mlo) / (mhi - mlo)
    inside = (u > 0.04) & (u < 0.96) & (v > 0.04) & (v < 0.96)
    if not inside.any():
        return None
    verts, u, v = verts[inside], u[inside], v[inside]
    step = max(1, len(u) // 400)
    verts, u, v = verts[::step], u[::step], v[::step]
    w, h = LABEL_POINTS[0] * len(text) / (8.0 * 72.0), LABEL_POINTS[1] / (5.5 * 72.0)
    room = np.full(len(u), np.inf)
    for (bu, bv, bw, bh) in placed:  # separation in half-sizes: ≥ 1 keeps the boxes apart
        du = np.abs(u - (bu + bw / 2)) / ((w + bw) / 2)
        dv = np.abs(v - (bv + bh / 2)) / ((h + bh) / 2)
        room = np.minimum(room, np.maximum(du, dv))
    i = int(np.argmax(room))
    placed.append((u[i] - w / 2, v[i] - h / 2, w, h))
    return float(verts[i, 0]), float(verts[i, 1]), text


def families(spec: Spec, design: dict, family, prefilter=None, title: str = "",
             settings: ViewSettings | None = None, points_per_decade: int = 60):
    """Closed-loop magnitude families (shaded envelope over members) against each spec bound.

    One panel per spec, drawn as its kind states its bounds: the envelope over members
    against the bound(s) on ``|f|``, or, for a kind whose bounds hold for a fitted prefilter
    (a spread), the spread against the allowed spread and, with a prefilter, the envelope of
    ``|F·T|`` against ``|T_U|`` and ``|T_L|``.

    Returns
    -------
    fig, data : Figure, dict
        ``data[spec name]``: ``omega``, ``max_db``, ``min_db``, ``bound_db`` (one bound) or
        ``upper_db`` and ``lower_db`` (two), or ``spread_db`` and ``allowed_db``.
    """
    st = resolve(spec, settings)
    design = spec.validate_design(design)
    panels = len(spec.specs) + (1 if prefilter is not None and "tracking" in st.nodes else 0)
    cols = 2 if panels > 1 else 1
    rows = (panels + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 3.8 * rows), squeeze=False)
    axes = axes.ravel()
    data: dict = {}
    k = 0
    for item in spec.specs:
        w = item.omega.grid(points_per_decade)  # over measured blocks: the measured frequencies
        f_db = db(frequency_response(spec, family, design, {"f": item.expr}, w)["f"])
        hi, lo = f_db.max(axis=0), f_db.min(axis=0)
        ax = axes[k]
        k += 1
        name = f"{item.label} {item.name}".strip()
        kind = kind_of(item)
        envelope = kind.envelope(item)
        if kind.fits_prefilter:
            allowed = allowed_db(spec, item, w)
            ax.plot(w, hi - lo, "C0", lw=1.5, label="spread max−min |T| over members")
            ax.plot(w, allowed, "r--", lw=1.5, label="allowed |T_U|/|T_L|")
            ax.set_ylabel("spread (dB)")
            data[item.name] = {"omega": w, "spread_db": hi - lo, "allowed_db": allowed, "max_db": hi, "min_db": lo}
            if prefilter is not None and item is spec.specs[st.nodes.get("tracking", -1)]:
                ax2 = axes[k]
                k += 1
                fdb = db(prefilter(1j * w))
                ax2.fill_between(w, lo + fdb, hi + fdb, color="C0", alpha=0.35, label="|F·T| over members")
                ax2.plot(w, db(bound_response(spec, envelope["upper"], w)), "r--", label="|T_U|")
                ax2.plot(w, db(bound_response(spec, envelope["lower"], w)), "m--", label="|T_L|")
                ax2.set_xscale("log")
                ax2.set_xlabel("frequency ω (rad/s)")
                ax2.set_ylabel("magnitude (dB)")
                ax2.set_title(f"{item.label} absolute tracking with F = {prefilter.text()}", fontsize=9)
                ax2.legend(fontsize=8)
                data["absolute_tracking"] = {"omega": w, "max_db": hi + fdb, "min_db": lo + fdb}
        else:
            ax.fill_between(w, lo, hi, color="C0", alpha=0.35, label=f"|{item.expr_name}| over {len(family)} members")
            ax.set_ylabel(f"|{item.expr_name}(jω)| (dB)")
            data[item.name] = {"omega": w, "max_db": hi, "min_db": lo}
            for side in ("upper", "lower"):
                if side in envelope:
                    bound = db(bound_response(spec, envelope[side], w))
                    style = "m--" if side == "lower" and len(envelope) == 2 else "r--"
                    ax.plot(w, bound, style, lw=1.5, label=f"bound ({item.kind})")
                    data[item.name]["bound_db" if len(envelope) == 1 else f"{side}_db"] = bound
        ax.set_xscale("log")
        ax.set_xlabel("frequency ω (rad/s)")
        ax.set_title(name, fontsize=10)
        ax.legend(fontsize=8)
    for ax in axes[k:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    fixed_layout(fig, left=0.8, right=0.2, bottom=0.55, top=0.7 if title else 0.4, wspace=0.85, hspace=0.85)
    return fig, data


def _legend(ax, loc: str) -> None:
    """A legend, if anything on ``ax`` is labelled (a design without that response has none)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc=loc)


def _pade_note(spec: Spec) -> str:
    """The title's note on a delayed spec's step responses (a Padé model of the delay)."""
    from qftopt.evaluate.response import STEP_PADE_ORDER

    return f" (delays: Padé order {STEP_PADE_ORDER})" if spec.delayed else ""


def steps(spec: Spec, figures: dict, title: str = "", settings: ViewSettings | None = None):
    """Step responses, one column per design: reference step (with its prefilter) against the
    T_L and T_U steps, and the unit disturbance step, labelled with the output and units of
    the spec's views (``views.output_name``, ``output_unit``, ``disturbance_unit``). Each
    design has its own time axis (its simulated time, or ``views.step_plot_duration`` if
    shorter): a fast design is not squeezed into a slow one's seconds.

    Parameters
    ----------
    figures : dict
        Design name → :class:`~qftopt.views.timedomain.StepFigures`.
    settings : ViewSettings, optional
        The spec's own by default; a ``settling_time`` is drawn beside the measured one.
    """
    st = resolve(spec, settings)
    out, ou, du = st.output_name or "output", st.output_unit or "", st.disturbance_unit or ""
    ref_label = f"{out} ({ou} per {ou} of step)" if ou else f"{out} (per unit step)"
    peaks = [np.nanmax(np.abs(f.disturbance)) for f in figures.values() if f.disturbance is not None]
    factor, dunit = scaled_unit(max(peaks, default=0.0), ou)
    dist_label = f"{out} ({dunit} per {du})" if (dunit and du) else (
        f"{out} ({dunit} per unit disturbance)" if dunit else f"{out} (per unit disturbance)")
    names = list(figures)
    fig, axes = plt.subplots(2, len(names), figsize=(5.2 * len(names), 7), squeeze=False, sharey="row")
    for j, name in enumerate(names):
        f = figures[name]
        tmax = f.t[-1]
        ax = axes[0, j]
        if f.reference is not None:
            ax.fill_between(f.t, f.reference.min(axis=0), f.reference.max(axis=0), color="C0", alpha=0.35,
                            label=f"F·T, {len(f.family)} members")
            ax.plot(f.t, f.reference[0], "C0", lw=1, label="nominal member")
        if f.y_upper is not None:
            ax.plot(f.t, f.y_upper, "r--", lw=1.2, label="T_U step")
            ax.plot(f.t, f.y_lower, "m--", lw=1.2, label="T_L step")
        ax.set_xlim(0, tmax if st.step_plot_duration is None else min(tmax, st.step_plot_duration))
        ax.set_title(f"{name}: reference unit step{_pade_note(spec)}", fontsize=10)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(ref_label)
        _legend(ax, loc="lower right")
        ax = axes[1, j]
        if f.disturbance is not None:
            if len(f.family) <= 60:  # the oscillation of single members shows
                ax.plot(f.t, factor * f.disturbance[1:].T, color="C1", lw=0.5, alpha=0.5)
                ax.plot([], [], color="C1", lw=0.5, label=f"{len(f.family)} members")
            else:
                ax.fill_between(f.t, factor * f.disturbance.min(axis=0), factor * f.disturbance.max(axis=0),
                                color="C1", alpha=0.35, label=f"{len(f.family)} members")
            ax.plot(f.t, factor * f.disturbance[0], "k", lw=1.2, label="nominal member")
            worst = np.nanmax(f.settling_time)
            ax.axvline(worst, color="k", ls=":", label=f"2 % of peak after {worst:.2f} s (worst)")
            if st.settling_time is not None:
                ax.axvline(st.settling_time, color="r", ls="--", lw=0.8, label=f"{st.settling_time:g} s (required)")
        ax.set_xlim(0, tmax if st.step_plot_duration is None else min(tmax, st.step_plot_duration))
        ax.set_title(f"{name}: unit disturbance step{_pade_note(spec)}", fontsize=10)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(dist_label)
        _legend(ax, loc="upper right")
    if title:
        fig.suptitle(title)
    fixed_layout(fig, left=0.8, right=0.2, bottom=0.55, top=0.7 if title else 0.4, wspace=0.75, hspace=0.85)
    return fig
