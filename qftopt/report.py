"""One self-contained HTML page per problem: every design side by side, plots embedded.

:func:`analyze` gathers, for one design, the checker's verdict, the QFT bounds, the fitted
prefilter (verified by the checker), a published prefilter held fixed (the spec's
``views.reference_prefilter``), and the step-response
figures; :func:`write_report` renders the page; :func:`make_plots` writes the figures as
files. All numbers carry their unit.

Each figure is drawn once per format (:func:`render_figures`): the page embeds the very PNG
bytes the files hold. The independent pieces of work (the designs' analyses, the figures,
the nonlinear simulations) are spread over forked worker processes, one per core
(:func:`qftopt.common.workers.fork_map`; serial where ``fork`` is unavailable or with
``QFTOPT_WORKERS=1``); the results are the same as the serial ones.
"""

from __future__ import annotations

import base64
import html
import os
from functools import partial

import numpy as np

from qftopt.common.verdicts import short_verdict
from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem
from qftopt.views import loops, plot
from qftopt.views import prefilter as pf
from qftopt.views.bounds import compute_bounds
from qftopt.kinds import kind_of
from qftopt.verify.check import check
from qftopt.common.output import check_output_path, write_text
from qftopt.spec.format import Spec, load_spec
from qftopt.views.text import format_design, format_member, scaled_unit
from qftopt.views.timedomain import step_figures
from qftopt.views.settings import ViewSettings, resolve


def analyze(spec: Spec, design: dict, settings: ViewSettings | None = None, report=None,
            bounds: bool = True) -> dict:
    """Everything the views show about one design.

    ``bounds=False`` leaves out the QFT bounds and the loop margins at the design frequencies
    (the Nichols chart's data, about half the time of the analysis), for the JSON of
    ``qftopt solve``, which carries only the prefilter and the time-domain summary.

    Returns
    -------
    dict
        ``design``, ``check`` (CheckReport), ``bounds`` (Bounds), ``loop_margins`` (spec →
        dB per design frequency), ``prefilter`` (fitted Prefilter), ``prefilter_check``
        (CheckReport of absolute tracking with it), ``reference_f`` (worst absolute-tracking
        margin of ``views.reference_prefilter`` on the checker's members, dB, and where),
        ``steps`` (StepFigures) and ``time`` (their summary); with measured blocks only the
        check, the bounds and the loop margins (``steps`` and ``time`` are ``None``).
    """
    design = spec.validate_design(design)
    out: dict = {"design": design, "check": report if report is not None else check(spec, design)}
    if not spec.specs:  # response specs only: no QFT bounds, prefilter or tracking steps to show
        out["steps"] = None
        out["time"] = None
        return out
    st = resolve(spec, settings)
    if bounds:
        out["bounds"] = compute_bounds(spec, design, st)
        out["loop_margins"] = out["bounds"].loop_margins(spec, design, st)
        if spec.mimo is not None:  # a chart per loop, the other loops closed
            out["loop_bounds"] = loops.loop_bounds(spec, design, st)
    f = None
    if spec.measured:
        # measured blocks: known at their measured frequencies only, no time-domain model, and
        # no prefilter fit (it needs the closed loop between them)
        out["steps"] = None
        out["time"] = None
        return out
    if "tracking" in st.nodes and "reference" in st.nodes:
        data = pf.tracking_data(spec, design, st)
        from qftopt.common.workers import parent_blas

        with parent_blas():  # in a worker process: the fit as the serial path does it
            f = pf.fit_prefilter(spec, design, st, data=data)
        out["prefilter"] = f
        out["prefilter_check"] = pf.verify_absolute_tracking(spec, design, f, st)
        fixed = pf.reference_prefilter(spec, st)
        if fixed is not None:  # a published prefilter held fixed
            m = pf.tracking_margins(fixed, data)
            out["reference_f"] = {"margin_db": float(m.min()), "omega": float(data["omega"][np.argmin(m)])}
            mn = pf.member_margins(fixed, data)[0]  # member 0 is the nominal member
            out["reference_f"].update(nominal_margin_db=float(mn.min()),
                                      nominal_omega=float(data["omega"][np.argmin(mn)]))
        out["tracking_family"] = data["family"]
    out["steps"] = step_figures(spec, design, f, st)
    out["time"] = out["steps"].summary(spec)
    return out


def analyze_all(spec: Spec, designs: dict, reports: dict | None = None, bounds: bool = True,
                quiet: bool = False, workers: int | None = None, settings: ViewSettings | None = None) -> dict:
    """:func:`analyze` for every design (name → tunable values), with progress on stderr when
    it is a terminal. The designs are analyzed in forked worker processes
    (:func:`qftopt.common.workers.fork_map`, ``workers`` of them, default one per core)."""
    from qftopt.common.progress import progress, status
    from qftopt.common.workers import fork_map
    from qftopt.spec.views import SAMPLED_VIEWS

    if spec.sampled is not None:
        raise SpecError(SAMPLED_VIEWS, "sampling_time", file=spec.file)
    reports = reports or {}
    items = list(designs.items())
    bar = progress(items, "views", unit="design", quiet=quiet)
    if not hasattr(bar, "update"):
        bar = None

    def one(item):
        name, design = item
        a = analyze(spec, design, settings, report=reports.get(name), bounds=bounds)
        if name in reports:  # the caller's report object: not sent back through the pipe
            a["check"] = None
        return a

    def each(i):
        status(bar, items[i][0])
        bar.update(1)

    done = fork_map(one, items, workers, each=each if bar is not None else None)
    if bar is not None:
        bar.close()
    out = {}
    for (name, _), a in zip(items, done):
        if name in reports and a.get("check", 0) is None:
            a["check"] = reports[name]
        out[name] = a
    return out


def _nichols_figure(spec, name: str, a: dict, settings=None):
    return plot.nichols(spec, a["design"], a["bounds"], f"{name}: QFT bounds and nominal loop", settings)[0]


def _loop_figure(spec, name: str, a: dict, i: int, settings=None):
    st = loops.loop_settings(spec, i, settings)
    return plot.nichols(spec, a["design"], a["loop_bounds"][i], f"{name}, {loops.title(spec, i)}", st)[0]


def _families_figure(spec, name: str, a: dict, settings=None):
    fam = a.get("tracking_family") or pf.checker_members(spec)
    return plot.families(spec, a["design"], fam, a.get("prefilter"), f"{name}: closed-loop families", settings)[0]


def _steps_figure(spec, analyses: dict, settings=None):
    return plot.steps(spec, {n: a["steps"] for n, a in analyses.items()}, settings=settings)


def _response_figure(spec, item, name: str, a: dict):
    from qftopt.kinds import kind_of
    from qftopt.views.responses import DRAW

    return DRAW[kind_of(item).view](spec, item, a["design"], mem.design_members(spec), f"{name}: {item.name}")[0]


def figure_makers(spec, analyses: dict, settings: ViewSettings | None = None) -> dict:
    """File stem → function drawing that figure: the Nichols chart and the closed-loop families
    of every design, and the step responses of all designs (``steps``, not for measured
    blocks: they have no time-domain model), in page order."""
    makers = {}
    for name, a in analyses.items():
        if a.get("loop_bounds"):
            for i in a["loop_bounds"]:
                makers[f"nichols_{_slug(name)}_loop{i + 1}"] = partial(_loop_figure, spec, name, a, i, settings)
            makers[f"families_{_slug(name)}"] = partial(_families_figure, spec, name, a, settings)
        elif a.get("bounds") is not None:
            makers[f"nichols_{_slug(name)}"] = partial(_nichols_figure, spec, name, a, settings)
            makers[f"families_{_slug(name)}"] = partial(_families_figure, spec, name, a, settings)
        for item in spec.responses:
            makers[f"{_slug(item.name)}_{_slug(name)}"] = partial(_response_figure, spec, item, name, a)
    if spec.specs and all(a.get("steps") is not None for a in analyses.values()):
        makers["steps"] = partial(_steps_figure, spec, analyses, settings)  # none for measured blocks
    return makers


_COST = {"steps": 0, "families": 1, "nichols": 2}  # longest first, for the worker processes


def _by_cost(stems) -> list:
    return sorted(stems, key=lambda k: _COST.get(k.split("_", 1)[0], 3))


def render_figures(spec, analyses: dict, settings: ViewSettings | None = None, formats=plot.FORMATS,
                   workers: int | None = None) -> dict:
    """Every figure of :func:`figure_makers` drawn once per format: file stem → format → bytes
    (the figures in forked worker processes, longest first)."""
    from qftopt.common.workers import fork_map

    makers = figure_makers(spec, analyses, settings)
    order = _by_cost(makers)
    done = dict(zip(order, fork_map(lambda k: plot.render(makers[k](), formats), order, workers)))
    return {k: done[k] for k in makers}


def render_outputs(spec, designs: dict, analyses: dict, settings: ViewSettings | None = None,
                   formats=plot.FORMATS, simulation: bool = True, quiet: bool = False,
                   workers: int | None = None) -> dict:
    """The figures and, with ``simulation`` (when the spec asks for them in the report, see
    :func:`simulation_results`), the nonlinear simulations and their report images, all in one
    pool of forked worker processes.

    Returns
    -------
    dict
        ``figures`` (file stem → format → bytes, as :func:`render_figures`), ``simulation``
        (name → the model's result, :meth:`qftopt.validation.NonlinearModel.simulate`, or
        ``False`` when there is none) and ``simulation_images`` (name → PNG bytes).
    """
    from qftopt.common.progress import progress
    from qftopt.common.workers import fork_map
    from qftopt.validation import spec_validation

    spec = load_spec(spec)
    makers = figure_makers(spec, analyses, settings)
    found = spec_validation(spec) if simulation else None
    tasks = []
    if found is not None and found.in_report:
        model = found.model
        fitted = _fitted_prefilters(analyses)
        sim_designs = designs or {n: a["design"] for n, a in analyses.items()}

        def simulate(n):
            r = model.simulate(spec, {n: sim_designs[n]}, fitted_prefilters=fitted, settings=settings, workers=1,
                               quiet=True)[n]
            return r, model.result_png(r)

        tasks += [partial(simulate, n) for n in sim_designs]  # the longest: first
    n_sim = len(tasks)
    order = _by_cost(makers)
    tasks += [partial(lambda k: plot.render(makers[k](), formats), k) for k in order]
    bar = progress(range(len(tasks)), "figures and simulations", total=len(tasks), unit="task", quiet=quiet)
    done = fork_map(lambda f: f(), tasks, workers,
                    each=(lambda i: bar.update(1)) if hasattr(bar, "update") else None)
    if hasattr(bar, "close"):
        bar.close()
    figs = dict(zip(order, done[n_sim:]))
    out = {"figures": {k: figs[k] for k in makers}, "simulation": False, "simulation_images": {}}
    if n_sim:
        names = list(sim_designs)
        out["simulation"] = {n: r for n, (r, _) in zip(names, done[:n_sim])}
        out["simulation_images"] = {n: png for n, (_, png) in zip(names, done[:n_sim])}
    return out


def make_plots(spec, designs: dict, out_dir: str, settings: ViewSettings | None = None,
               analyses: dict | None = None, figures: dict | None = None) -> list:
    """Write the Nichols chart and closed-loop families of every design, and the step responses
    of all designs side by side, as PNG and SVG into ``out_dir``.

    Parameters
    ----------
    spec : Spec or str or mapping
    designs : dict
        Design name → tunable values.
    out_dir : str
    analyses : dict, optional
        Precomputed :func:`analyze` results by name.
    figures : dict, optional
        Figures already drawn by :func:`render_figures` (file stem → format → bytes); they are
        written as they are (the report embeds the same PNG bytes).

    Returns
    -------
    list of str
        The files written.
    """
    spec = load_spec(spec)
    protect = [spec.file]
    check_output_path(out_dir, protect, folder=True)
    if figures is None:
        analyses = analyses or analyze_all(spec, designs, quiet=True, settings=settings)
        figures = render_figures(spec, analyses, settings)
    paths = []
    for stem, data in figures.items():
        paths += plot.write_figure(data, os.path.join(out_dir, stem), protect)
    return paths


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def _img(png: bytes) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def _e(x) -> str:
    return html.escape(str(x))


def _margin_cell(value: float, tol: float) -> str:
    cls = "ok" if value >= -tol else "bad"
    return f'<td class="{cls}">{value:+.3f} dB</td>'


_STYLE = """
body{font-family:system-ui,sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}
th{background:#eee}.ok{color:#07600e}.bad{color:#b00000;font-weight:bold}img{max-width:100%}
code{background:#f3f3f3;padding:0 3px}h2{border-bottom:2px solid #ccc;margin-top:1.6em}
"""


def render(spec: Spec, analyses: dict, optimum_name: str | None = None, extra: dict | None = None,
           simulation: dict | None = None, figures: dict | None = None, simulation_images: dict | None = None,
           settings: ViewSettings | None = None) -> str:
    """The HTML page for precomputed analyses (name → :func:`analyze` result).

    ``simulation``: results of :func:`simulation_results` (name → the model's result); if
    given, the page gains the model's section. ``figures``: the figures already
    drawn (file stem → format → bytes, :func:`render_figures`; their PNG is embedded), else
    they are drawn here; ``simulation_images``: the simulation figures' PNG by design."""
    if figures is None:
        figures = render_figures(spec, analyses, settings, formats=("png",))
    names = list(analyses)
    h = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>qftopt report: {_e(spec.name)}"
         f"</title><style>{_STYLE}</style></head><body>", f"<h1>qftopt report: {_e(spec.name)}</h1>"]
    if spec.description:
        h.append(f"<p>{_e(spec.description)}</p>")
    if spec.source:
        h.append(f"<p><i>Source:</i> {_e(spec.source)}</p>")
    h.append("<h2>Problem</h2><table><tr><th>uncertain parameter</th><th>min</th><th>nominal</th><th>max</th>"
             "<th>unit</th></tr>")
    for n in spec.uncertain:
        p = spec.parameters[n]
        h.append(f"<tr><td>{_e(n)}</td><td>{p.min:.4g}</td><td>{p.nominal:.4g}</td><td>{p.max:.4g}</td>"
                 f"<td>{_e(p.unit)}</td></tr>")
    h.append("</table>")
    if spec.scenarios:
        h.append(f"<p>Scenarios: {_e(', '.join(spec.scenarios))} (nominal: {_e(spec.nominal_scenario)}); "
                 f"{len(mem.design_members(spec))} design members.</p>")
    h.append("<table><tr><th>spec</th><th>kind</th><th>expression</th><th>bound</th><th>range</th></tr>")
    for it in spec.specs:
        bound = ", ".join(f"{key}: {ex.to_text(node)}" for key, node in it.bounds.items())
        h.append(f"<tr><td>{_e(it.label)} {_e(it.name)}</td><td>{it.kind}</td><td><code>{_e(it.expr_name)}</code></td>"
                 f"<td><code>{_e(bound)}</code></td><td>{it.omega.min:g}–{it.omega.max:g} rad/s</td></tr>")
    h.append(f"</table><p>Objective: minimize <code>{_e(spec.objective_text)}</code>.</p>")
    if extra:
        h.append("<h2>Solver</h2><table>" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>"
                                                  for k, v in extra.items()) + "</table>")
    h.append("<h2>Designs side by side</h2><table><tr><th></th>")
    h.extend(f"<th>{_e(n)}{' (optimum)' if n == optimum_name else ''}</th>" for n in names)
    h.append("</tr><tr><th>values</th>" + "".join(f"<td>{_e(format_design(spec, a['design']))}</td>"
                                                  for a in analyses.values()) + "</tr>")
    tol = spec.check.tolerance_db
    for k, it in enumerate(spec.specs):
        h.append(f"<tr><th>{_e(it.label)} {_e(it.name)} worst margin</th>")
        for a in analyses.values():
            r = a["check"].specs[k]
            h.append(_margin_cell(r.worst_margin_db, tol)[:-5] + f" at {r.omega:.4g} rad/s</td>")
        h.append("</tr>")
    h.append("<tr><th>stability</th>" + "".join(
        f"<td class='{'ok' if a['check'].stable else 'bad'}'>"
        + (f"all {a['check'].stability.members_checked} members stable, largest pole real part "
           f"{a['check'].stability.max_real_pole:.4g} 1/s" if a["check"].stable else
           f"UNSTABLE for {a['check'].stability.unstable_count} members") + "</td>" for a in analyses.values()) + "</tr>")
    h.append("<tr><th>checker verdict</th>" + "".join(
        f"<td class='{'ok' if a['check'].verdict in ('VERIFIED', 'CERTIFIED') else 'bad'}'>{short_verdict(a['check'])}</td>"
        for a in analyses.values()) + "</tr>")
    for j, it in enumerate(spec.responses):
        for i, q in enumerate(analyses[names[0]]["check"].responses[j].requirements):
            h.append(f"<tr><th>{_e(it.name)}: {_e(q.meaning)}</th>")
            for a in analyses.values():
                r = a["check"].responses[j].requirements[i]
                unit = {"deg": "°", "dB": " dB"}.get(r.margin_unit, "")
                h.append(f"<td class='{'ok' if r.met else 'bad'}'>{_e(kind_of(it).figure(r.name, r.value))}, margin "
                         f"{r.margin:+.4g}{unit}</td>")
            h.append("</tr>")
    if spec.specs:
        st = resolve(spec, settings)
        h.append(_prefilter_rows(analyses, tol, st.reference_prefilter_label))
        h.append(_time_rows(analyses, st.settling_time))
    h.append("</table>")
    if all(a.get("bounds") is not None for a in analyses.values()):
        h.append(_bounds_table(spec, analyses))
    for name, a in analyses.items():
        h.append(f"<h2>Design {_e(name)}{' (optimum)' if name == optimum_name else ''}</h2>")
        h.append(f"<p>{_e(format_design(spec, a['design']))}</p>")
        for stem in [f"nichols_{_slug(name)}", f"families_{_slug(name)}"] + [
                f"{_slug(it.name)}_{_slug(name)}" for it in spec.responses]:
            if stem in figures:
                h.append(_img(figures[stem]["png"]))
        for r in a["check"].specs:
            h.append(f"<p>{_e(r.label)} {_e(r.name)}: worst member {_e(format_member(spec, r.member))}</p>")
    if "steps" in figures:
        h.append("<h2>Step responses</h2>")
        h.append(_img(figures["steps"]["png"]))
    elif spec.measured:
        h.append("<p>No step responses: measured blocks have no time-domain model.</p>")
    if simulation:
        from qftopt.validation import spec_validation

        h.append(spec_validation(spec).model.html_section(spec, simulation, simulation_images))
    h.append("<p><small>Generated by qftopt. Margins in dB, positive = met; checker tolerance "
             f"{tol:g} dB.</small></p></body></html>")
    return "\n".join(h)


def _prefilter_rows(analyses: dict, tol: float, label: str) -> str:
    if not any("prefilter" in a for a in analyses.values()):
        return ""
    row = ["<tr><th>fitted prefilter F(s)</th>"]
    for a in analyses.values():
        f = a.get("prefilter")
        row.append(f"<td>{_e(f.text())}<br>num {_e([round(c, 6) for c in f.num])}, den "
                   f"{_e([round(c, 6) for c in f.den])}</td>" if f else "<td>–</td>")
    row.append("</tr><tr><th>absolute tracking with fitted F (checker)</th>")
    for a in analyses.values():
        c = a.get("prefilter_check")
        if c is None:
            row.append("<td>–</td>")
            continue
        w = min(c.specs, key=lambda r: r.worst_margin_db)
        row.append(_margin_cell(w.worst_margin_db, tol)[:-5] + f" at {w.omega:.4g} rad/s</td>")
    if any("reference_f" in a for a in analyses.values()):
        row.append(f"</tr><tr><th>absolute tracking with {_e(label)} held fixed</th>")
        for a in analyses.values():
            p = a.get("reference_f")
            row.append(_margin_cell(p["margin_db"], tol)[:-5] + f" at {p['omega']:.3g} rad/s (nominal member "
                       f"{p['nominal_margin_db']:+.3f} dB at {p['nominal_omega']:.3g} rad/s)</td>" if p else
                       "<td>–</td>")
    row.append("</tr>")
    return "".join(row)


def _time_rows(analyses: dict, settling_time: float | None = None) -> str:
    rows = []
    first = next(iter(analyses.values()))["time"]
    if first is None:
        return ""  # measured blocks: no time domain
    b = first.get("bounds", {})
    rise_note = (f" (T_U {b['rise_time_upper']:.3g} s … T_L {b['rise_time_lower']:.3g} s)"
                 if "rise_time_upper" in b else "")
    over_note = f" (T_U {b['overshoot_upper']:.3g} %)" if "overshoot_upper" in b else ""
    settle_note = f" (required: {settling_time:g} s)" if settling_time is not None else ""
    labels = [("rise_time_90", "reference step: 90 % rise time, worst (range)", rise_note),
              ("overshoot", "reference step: overshoot, worst", over_note),
              ("disturbance_settling_2pct", "disturbance step: |y| < 2 % of peak after, worst", settle_note),
              ("disturbance_peak", "disturbance step: peak, worst", "")]
    peaks = [a["time"]["disturbance_peak"]["value"] for a in analyses.values() if "disturbance_peak" in a["time"]]
    for key, label, note in labels:
        rows.append(f"<tr><th>{_e(label)}{_e(note)}</th>")
        for a in analyses.values():
            v = a["time"].get(key)
            if v is None:
                rows.append("<td>–</td>")
            elif key == "disturbance_peak":
                factor, unit = scaled_unit(max(peaks), v["unit"])
                rows.append(f"<td>{v['value'] * factor:.4g} {_e(unit)}</td>")
            else:
                rows.append(f"<td>{v['value']:.4g} {v['unit']} ({v['min']:.4g}…{v['max']:.4g} {v['unit']})</td>")
        rows.append("</tr>")
    return "".join(rows)


def _bounds_table(spec: Spec, analyses: dict) -> str:
    h = ["<h2>Nominal loop against the bounds B(ω)</h2><p>Worst margin over the template (design members) of "
         "each spec for the nominal loop at the design frequencies, dB (– where ω is outside the spec's range)."
         "</p><table><tr><th>design</th><th>spec</th>"]
    omega = next(iter(analyses.values()))["bounds"].omega
    h.extend(f"<th>{w:g} rad/s</th>" for w in omega)
    h.append("</tr>")
    for name, a in analyses.items():
        for sname, vals in a["loop_margins"].items():
            h.append(f"<tr><td>{_e(name)}</td><td>{_e(sname)}</td>" + "".join(
                "<td>–</td>" if np.isnan(v) else f"<td class='{'ok' if v >= 0 else 'bad'}'>{v:+.2f}</td>"
                for v in vals) + "</tr>")
    h.append("</table>")
    return "".join(h)


def _fitted_prefilters(analyses: dict | None) -> dict:
    """Design name → the prefilter :func:`analyze` fitted for it."""
    return {n: a["prefilter"] for n, a in (analyses or {}).items() if a.get("prefilter") is not None}


def simulation_results(spec: Spec, designs: dict, analyses: dict | None = None, settings=None):
    """Simulations of the designs on the nonlinear model of the spec's ``simulation:`` section
    (:func:`qftopt.validation.spec_validation`) for the report, or ``None`` when the spec has no
    such section or it says ``report: false``. The model is given the prefilters :func:`analyze`
    fitted, so a section that asks for fitted prefilters refits nothing."""
    from qftopt.validation import spec_validation

    found = spec_validation(spec)
    if found is None or not found.in_report:
        return None
    return found.model.simulate(spec, designs, fitted_prefilters=_fitted_prefilters(analyses), settings=settings)


def write_report(spec, designs: dict, path: str, optimum_name: str | None = None, extra: dict | None = None,
                 settings: ViewSettings | None = None, analyses: dict | None = None,
                 simulation=None, figures: dict | None = None, simulation_images: dict | None = None) -> str:
    """Analyze every design and write the HTML report atomically (never over the spec).

    Parameters
    ----------
    spec : Spec or str or mapping
    designs : dict
        Design name → tunable values (the optimum and the reference designs).
    path : str
        The ``.html`` file.
    optimum_name : str, optional
        Which design is the optimizer's result (marked in the page).
    extra : dict, optional
        Solver facts shown as a table (name → value, units in the text).
    simulation : None, bool or dict, optional
        The nonlinear-simulation section: ``None`` (default) adds it when the spec has a
        ``simulation:`` section (unless it says ``report: false``); ``False`` skips it;
        a dict is used as precomputed :func:`simulation_results`.
    figures, simulation_images : dict, optional
        Figures already drawn (:func:`render_outputs`): embedded as they are; else they are
        drawn (in forked worker processes, as are the simulations).

    Returns
    -------
    str
        The path written.
    """
    spec = load_spec(spec)
    check_output_path(path, protect=[spec.file])
    analyses = analyses or analyze_all(spec, designs, quiet=True, settings=settings)
    if simulation is None or simulation is True:
        sim_designs = designs or {n: a["design"] for n, a in analyses.items()}
        simulation = simulation_results(spec, sim_designs, analyses, settings)
    elif simulation is False:
        simulation = None
    if figures is None:  # drawn by render
        page = render(spec, analyses, optimum_name, extra, simulation, settings=settings)
    else:
        page = render(spec, analyses, optimum_name, extra, simulation, figures=figures,
                      simulation_images=simulation_images, settings=settings)
    return write_text(path, page, protect=[spec.file])
