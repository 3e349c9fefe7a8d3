"""Evidence that the paper optimum is global: a grid scan of the tunable box on the sampled problem.

Usage::

    python bench/scan_global.py [SPEC] [--out docs/global_optimality.md] [--ki N] [--kpl N] [--tau N] [--kp-step DKP]

Method
------
1. ``qftopt.solve`` (through :class:`qftopt.synthesis.rounds.Rounds`) gives the optimum Kp* and the final
   sample set (members × frequencies per spec) of its exchange rounds.
2. The sampled problem is a *relaxation* of the continuous one (it has fewer constraints), so a
   design that is infeasible on the samples is infeasible on the continuous family too. If no
   grid design (Ki, K_PL, tau_HP, Kp) with Kp < Kp* is feasible on the samples, none of them
   beats the optimum. A grid cannot exclude an off-grid design, so the scan also reports how
   close to feasible the grid gets below Kp* (the largest worst sampled margin), the margin
   change between neighbouring grid points, the smallest Kp when the margin test is relaxed by
   eps dB, and it polishes the best grid designs of distinct regions with the solver's own local
   solve on the same samples: if they all end at Kp*, no other basin was found.
3. Every closed-loop expression of the paper structure is a Möbius (linear-fractional) function
   of Kp at each sample: f(Kp) = (a·Kp + b)/(c·Kp + 1). For each triple (Ki, K_PL, tau_HP) the
   script evaluates every spec expression with a numpy copy of the NLP's own expression split
   (the plant data of each sample from :class:`qftopt.synthesis.nlp.SampleSet`) at three Kp values, fits
   (a, b, c) per sample, validates the fit at two more Kp values (the largest error is printed),
   and then evaluates |f|² on the whole Kp grid as ratios of quadratics in Kp (matrix
   products), so no monotonicity in Kp is assumed.
4. A sample is met when its margin is ≥ −1e-4 dB (the solver's own feasibility tolerance).
   The smallest sampled-feasible Kp per triple is recorded; the overall smallest is compared
   with Kp*; every scan point with Kp < Kp* is checked by the full checker ``qftopt.check``;
   and the best grid points of the distinct basins are polished by the solver's own local
   solve on the same samples.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import qftopt  # noqa: E402
from qftopt.expressions import expr as ex  # noqa: E402
from qftopt.synthesis import rounds as sy  # noqa: E402
from qftopt.kinds import kind_of  # noqa: E402
from qftopt.spec.format import load_spec  # noqa: E402

TOL_DB = 1e-4
"""A sample counts as met when its margin is at least −TOL_DB (dB): the solver's feasibility test."""

KP_BLOCK = 64
"""Kp values evaluated at once (arrays of samples × KP_BLOCK stay in cache)."""


def _evaluate(model, tun: dict, slots: list):
    """Numpy evaluation of a spec expression: slots (complex per sample) × designs (column vectors)."""
    spec, memo = model.spec, {}

    def ev(node):
        if not model.depends(node):
            return slots[model._slot_index[ex.to_text(node)]]
        if isinstance(node, ex.Name):
            if node.id in spec.tunables:
                return tun[node.id]
            if node.id not in memo:
                memo[node.id] = ev(spec.blocks[node.id])
            return memo[node.id]
        if isinstance(node, ex.Neg):
            return -ev(node.operand)
        if isinstance(node, ex.Pow):
            return ev(node.base) ** node.exponent
        a, b = ev(node.left), ev(node.right)
        return {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[node.op](a, b)

    out = ev(model.item.expr)
    return np.broadcast_to(out, (len(next(iter(tun.values()))), slots[0].shape[-1])) if np.ndim(out) < 2 else out


def _slots(ss) -> list:
    d = ss.data
    return [d[:, 2 * i] + 1j * d[:, 2 * i + 1] for i in range(d.shape[1] // 2)]


def _mobius(ss, slots, triples: np.ndarray, kps: tuple, fixed: dict):
    """Per triple and sample, (a, b, c) with f(Kp) = (a Kp + b)/(c Kp + 1); and the fit's dB error."""
    n = len(triples)
    k0, k1, k2 = kps[:3]
    vals = []
    for k in kps:
        tun = dict(fixed)
        tun.update(Kp=np.full((n, 1), k), Ki=triples[:, :1], K_PL=triples[:, 1:2], tau_HP=triples[:, 2:3])
        with np.errstate(all="ignore"):
            vals.append(_evaluate(ss.model, tun, slots))
    t0, t1, t2 = vals[:3]
    assert k0 == 0.0
    with np.errstate(all="ignore"):
        r1, r2 = (t1 - t0) / k1, (t2 - t0) / k2
        c = (r1 - r2) / (t2 - t1)
        a = r1 + c * t1
        # Where f does not depend on Kp (t1 == t2 exactly), f = t0: a = c = 0.
        flat = ~np.isfinite(c) | (t2 == t1)
        c = np.where(flat, 0.0, c)
        a = np.where(flat, 0.0, a)
        b = t0
        err = 0.0
        for k, t in zip(kps[3:], vals[3:]):
            fit = (a * k + b) / (c * k + 1)
            e = np.abs(20 * np.log10(np.abs(fit)) - 20 * np.log10(np.abs(t)))
            err = max(err, float(np.nanmax(e)))
    return a, b, c, err


def scan(run, ki_grid, kpl_grid, tau_grid, kp_grid, chunk: int = 64, log=print):
    """Worst sampled margin (dB, over every spec and sample) at every grid design.

    Returns the triples (Ki, K_PL, tau_HP), the matrix ``W`` (triples × Kp grid) of worst margins,
    and the largest error (dB) of the Möbius fit at the validation Kp values.
    """
    spec = run.spec
    sets = run.exchange.samples.sets
    fixed = {n: np.array([[t.fixed]]) for n, t in spec.tunables.items() if t.fixed is not None}
    triples = np.array([(ki, kpl, tau) for ki in ki_grid for kpl in kpl_grid for tau in tau_grid], dtype=float)
    K = np.stack([kp_grid ** 2, kp_grid, np.ones_like(kp_grid)])  # (3, nk)
    W = np.full((len(triples), len(kp_grid)), np.inf)
    slot_data = [_slots(ss) for ss in sets]
    kmax = float(kp_grid[-1])
    kps = (0.0, 0.5 * kmax, kmax, 0.23 * kmax, 0.81 * kmax)
    fit_err = 0.0
    t0 = time.perf_counter()
    for start in range(0, len(triples), chunk):
        tr = triples[start:start + chunk]
        coeffs = [_mobius(ss, sl, tr, kps, fixed) for ss, sl in zip(sets, slot_data)]
        fit_err = max([fit_err] + [c[3] for c in coeffs])
        for j in range(len(tr)):
            w = np.full(len(kp_grid), np.inf)
            for ss, (a, b, c, _) in zip(sets, coeffs):
                aj, bj, cj = a[j], b[j], c[j]
                kind = {("max",): "upper", ("min",): "lower"}.get(kind_of(ss.model.item).extremes, "spread")
                # |f(Kp)|^2 = num/den, both quadratics in Kp (matrix products over the Kp grid);
                # for upper/lower specs the bound |B|^2 is folded into den.
                cn = np.stack([np.abs(aj) ** 2, 2 * (aj * bj.conj()).real, np.abs(bj) ** 2], axis=1)
                cd = np.stack([np.abs(cj) ** 2, 2 * cj.real, np.ones(len(cj))], axis=1)
                if kind != "spread":
                    cd = cd * np.tile(10.0 ** (ss.bound / 10.0), ss.n_members)[:, None]
                m = np.empty(len(kp_grid))
                with np.errstate(all="ignore"):
                    for lo in range(0, len(kp_grid), KP_BLOCK):  # blocks that stay in cache
                        Kb = K[:, lo:lo + KP_BLOCK]
                        num, den = cn @ Kb, cd @ Kb
                        if kind == "upper":  # margin = 10log10(min B^2 den/num)
                            m[lo:lo + KP_BLOCK] = 10.0 * np.log10(np.min(np.divide(den, num, out=den), axis=0))
                        elif kind == "lower":
                            m[lo:lo + KP_BLOCK] = 10.0 * np.log10(np.min(np.divide(num, den, out=num), axis=0))
                        else:
                            p = np.divide(num, den, out=num).reshape(ss.n_members, len(ss.omega), -1)
                            spread = 10.0 * np.log10(p.max(axis=0) / p.min(axis=0))
                            m[lo:lo + KP_BLOCK] = (ss.bound[:, None] - spread).min(axis=0)
                w = np.minimum(w, np.where(np.isnan(m), -np.inf, m))
            W[start + j] = w
        done = min(start + chunk, len(triples))
        if (start // chunk) % 20 == 0 or done == len(triples):
            feas = W[:done] >= -TOL_DB
            kbest = kp_grid[np.argmax(feas, axis=1)][feas.any(axis=1)]
            log(f"  {done}/{len(triples)} triples, {time.perf_counter() - t0:.0f} s, smallest sampled-feasible "
                f"Kp so far {kbest.min() if len(kbest) else np.inf:.2f} V/m")
    return triples, W, fit_err


def _sample_margin(run, design) -> float:
    x = run.exchange.scaling.to_x(design)
    return float(min(np.min(ss.margins(x)) for ss in run.exchange.samples.sets))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", nargs="?", default="specs/paper.yaml")
    ap.add_argument("--out", default="docs/global_optimality.md")
    ap.add_argument("--ki", type=int, default=31, help="Ki grid points over [0, 60]")
    ap.add_argument("--kpl", type=int, default=16, help="K_PL grid points: 0 and a geometric grid up to 5e-5")
    ap.add_argument("--tau", type=int, default=16, help="tau_HP grid points, log-spaced over [0.005, 1]")
    ap.add_argument("--kp-step", type=float, default=0.02, help="Kp grid step, V/m")
    args = ap.parse_args(argv)
    lines: list = []

    def log(s=""):
        print(s, flush=True)
        lines.append(s)

    t_all = time.perf_counter()
    spec = load_spec(args.spec)
    run = sy.Rounds(spec, sy.SolveOptions())
    res = run.run()
    t_solve = time.perf_counter() - t_all
    opt = res.design
    kp_star = float(opt["Kp"])
    sets = run.exchange.samples.sets
    n_samples = sum(len(ss.data) for ss in sets)
    log(f"qftopt.solve: status {res.status}, Kp* = {kp_star:.4f} V/m, Ki = {opt['Ki']:.4f} V/(m s), "
        f"K_PL = {opt['K_PL']:.4e} V/Pa, tau_HP = {opt['tau_HP']:.5f} s ({t_solve:.1f} s)")
    log(f"final sample set: {n_samples} samples (" + ", ".join(
        f"{ss.model.item.name}: {ss.n_members} members x {len(ss.omega)} frequencies" for ss in sets) + ")")
    log(f"sampled worst margin at the optimum: {_sample_margin(run, opt):+.2e} dB")

    ki_grid = np.linspace(0.0, 60.0, args.ki)
    kpl_grid = np.concatenate([[0.0], np.geomspace(1e-8, 5e-5, args.kpl - 1)])
    tau_grid = np.geomspace(0.005, 1.0, args.tau)
    kp_grid = np.round(np.arange(0.0, kp_star + 1.0 + 1e-9, args.kp_step), 10)
    log(f"grid: Ki {len(ki_grid)} points on [0, 60] V/(m s) (step {ki_grid[1] - ki_grid[0]:g}); "
        f"K_PL {len(kpl_grid)} points, 0 and geometric 1e-8..5e-5 V/Pa; tau_HP {len(tau_grid)} points "
        f"log-spaced 0.005..1 s; Kp {len(kp_grid)} points 0..{kp_grid[-1]:.2f} V/m (step {args.kp_step:g}) "
        f"-> {len(ki_grid) * len(kpl_grid) * len(tau_grid)} triples, "
        f"{len(ki_grid) * len(kpl_grid) * len(tau_grid) * len(kp_grid):,} designs")

    # Sanity 1: the vectorized margins agree with SampleSet.margins at random designs.
    rng = np.random.default_rng(1)
    fixed = {n: np.array([[t.fixed]]) for n, t in spec.tunables.items() if t.fixed is not None}
    worst_diff = 0.0
    for _ in range(5):
        d = {"Kp": rng.uniform(0, 30), "Ki": rng.uniform(0, 60), "K_PL": rng.uniform(0, 5e-5),
             "tau_HP": float(np.exp(rng.uniform(np.log(0.005), 0)))}
        x = run.exchange.scaling.to_x(d)
        for ss in sets:
            tun = dict(fixed)
            tun.update({k: np.array([[v]]) for k, v in d.items()})
            f = 20 * np.log10(np.abs(_evaluate(ss.model, tun, _slots(ss))[0]))
            worst_diff = max(worst_diff, float(np.max(np.abs(f - ss.values_db(x).ravel()))))
    log(f"check of the vectorized evaluation against SampleSet.values_db (5 random designs): "
        f"largest difference {worst_diff:.1e} dB")

    t_scan = time.perf_counter()
    triples, W, fit_err = scan(run, ki_grid, kpl_grid, tau_grid, kp_grid, log=log)
    t_scan = time.perf_counter() - t_scan
    log(f"Moebius fit in Kp, largest error at the two validation Kp values: {fit_err:.1e} dB")

    def describe(k, kp):
        return (f"Kp {kp:.2f} V/m, Ki {triples[k, 0]:g} V/(m s), K_PL {triples[k, 1]:.3g} V/Pa, "
                f"tau_HP {triples[k, 2]:.4g} s")

    def design(k, kp):
        return {"Kp": float(kp), "Ki": float(triples[k, 0]), "K_PL": float(triples[k, 1]),
                "tau_HP": float(triples[k, 2])}

    # Sanity 2: the optimum's own (Ki, K_PL, tau_HP), with Kp* itself added to the Kp grid.
    own_kp = np.unique(np.concatenate([kp_grid, [kp_star]]))
    _, own_w, _ = scan(run, [opt["Ki"]], [opt["K_PL"]], [opt["tau_HP"]], own_kp, log=lambda s: None)
    j = int(np.searchsorted(own_kp, kp_star))
    log(f"the optimum's own (Ki, K_PL, tau_HP) scanned the same way: worst sampled margin "
        f"{own_w[0, j]:+.2e} dB at Kp*, {own_w[0, j - 1]:+.3f} dB at Kp = {own_kp[j - 1]:.2f}, "
        f"{own_w[0, j + 1]:+.3f} dB at Kp = {own_kp[j + 1]:.2f} (so the feasible Kp set of a fixed triple can "
        "be a narrow window; the grid below is read with a margin tolerance as well)")

    # 1. Sampled-feasible grid designs (margin >= -TOL_DB) and relaxed ones (>= -eps).
    log("smallest Kp on the grid whose worst sampled margin is >= -eps:")
    summary = {}
    for eps in (TOL_DB, 0.01, 0.05, 0.1, 0.25, 0.5):
        ok = W >= -eps
        if ok.any():
            kbest = np.where(ok.any(axis=1), kp_grid[np.argmax(ok, axis=1)], np.inf)
            k = int(np.argmin(kbest))
            summary[eps] = (kbest[k], k)
            log(f"  eps {eps:g} dB: Kp {kbest[k]:.2f} V/m ({kbest[k] - kp_star:+.2f} vs Kp*) at {describe(k, kbest[k])}; "
                f"{int(np.isfinite(kbest).sum())} triples have one")
        else:
            summary[eps] = (np.inf, None)
            log(f"  eps {eps:g} dB: none with Kp <= {kp_grid[-1]:.2f} V/m")
    # 2. The best worst margin any grid design reaches below Kp* - delta.
    log("largest worst sampled margin of any grid design with Kp <= Kp* - delta:")
    best_below = {}
    for delta in (0.0, 0.02, 0.5, 1.0, 2.0, 4.0):
        cols = kp_grid <= kp_star - delta
        if not cols.any():
            continue
        sub = W[:, cols]
        k, c = np.unravel_index(int(np.argmax(sub)), sub.shape)
        best_below[delta] = (float(sub[k, c]), int(k), float(kp_grid[cols][c]))
        log(f"  delta {delta:g} V/m: {sub[k, c]:+.3f} dB at {describe(k, kp_grid[cols][c])}")
    # Grid granularity: how much the worst margin changes between neighbouring grid triples near
    # the best designs (an estimate of how far the grid can miss a feasible point).
    shape = (len(ki_grid), len(kpl_grid), len(tau_grid), len(kp_grid))
    W4 = W.reshape(shape)
    finite = np.where(np.isfinite(W4), W4, np.nan)
    steps = []
    for ax in range(3):
        dW = np.abs(np.diff(finite, axis=ax))
        near = np.take(finite, range(finite.shape[ax] - 1), axis=ax) > -1.0
        steps.append(float(np.nanmedian(np.where(near, dW, np.nan))) if near.any() else np.nan)
    log("median change of the worst sampled margin between neighbouring grid points, where it is above -1 dB: "
        f"Ki {steps[0]:.3f} dB, K_PL {steps[1]:.3f} dB, tau_HP {steps[2]:.3f} dB")

    # 3. Every scan point with Kp < Kp* that is sampled-feasible: the full checker. And the grid
    #    design with the best margin below Kp*, for the record.
    feas_below = np.argwhere((W >= -TOL_DB) & (kp_grid[None, :] < kp_star))
    checked = []
    if len(feas_below):
        log(f"{len(feas_below)} grid designs with Kp < Kp* are sampled-feasible; full checker on each triple's smallest:")
        for k in np.unique(feas_below[:, 0]):
            kp = kp_grid[feas_below[feas_below[:, 0] == k, 1].min()]
            rep = qftopt.check(spec, design(k, kp))
            checked.append((design(k, kp), rep))
            log(f"  {describe(k, kp)}: {'VERIFIED' if rep.verified else 'NOT VERIFIED'}, worst margin "
                f"{rep.worst_margin_db:+.3f} dB")
    else:
        log("no grid design with Kp < Kp* is feasible even on the samples (a relaxation of the continuous problem)")
    if 0.0 in best_below:
        m, k, kp = best_below[0.0]
        rep = qftopt.check(spec, design(k, kp))
        log(f"full checker on the best-margin grid design below Kp* ({describe(k, kp)}): "
            f"{'VERIFIED' if rep.verified else 'NOT VERIFIED'}, worst margin {rep.worst_margin_db:+.3f} dB "
            f"(sampled {m:+.3f} dB)")

    # 4. Local solves from the best grid designs of distinct regions (relaxed eps = 0.5 dB).
    ok = W >= -0.5
    kb = np.where(ok.any(axis=1), kp_grid[np.argmax(ok, axis=1)], np.inf)
    log("local solves (the solver's own NLP, constraint generation on the same samples) from the best grid "
        "design (margin >= -0.5 dB) of each distinct region:")
    seeds, polished = [], []
    for k in np.argsort(kb):
        if not np.isfinite(kb[k]) or len(seeds) >= 6:
            break
        u = np.array([triples[k, 0] / 60.0, np.sqrt(triples[k, 1] / 5e-5), np.log(triples[k, 2]) / np.log(200)])
        if any(np.linalg.norm(u - s_) < 0.2 for s_ in seeds):
            continue
        seeds.append(u)
        sol = run.exchange.local_solve(run.exchange.scaling.to_x(design(k, kb[k])), False)
        dd = run.exchange.scaling.to_design(sol.x)
        polished.append((dd, sol))
        log(f"  from {describe(k, kb[k])} -> Kp {dd['Kp']:.4f}, Ki {dd['Ki']:.3f}, K_PL {dd['K_PL']:.3e}, "
            f"tau_HP {dd['tau_HP']:.5f} (sampled worst margin {sol.worst_sample_margin_db:+.1e} dB)")

    total = time.perf_counter() - t_all
    log(f"runtime: solve {t_solve:.1f} s, scan {t_scan:.1f} s, total {total:.1f} s "
        f"({os.cpu_count()} CPUs, Python {platform.python_version()})")

    kp_feas, _ = summary[TOL_DB]
    feas_polished = [d for d, sol in polished if sol.feasible]
    verdict = (f"Kp* = {kp_star:.4f} V/m. On the grid of {len(triples)} (Ki, K_PL, tau_HP) triples x "
               f"{len(kp_grid)} Kp values, ")
    if not len(feas_below):
        verdict += (f"no design with Kp < Kp* meets every spec on the solver's final samples (a relaxation of "
                    f"the continuous problem, so none meets them on the continuous family either); the smallest "
                    f"sampled-feasible grid Kp is {kp_feas:.2f} V/m. ")
    else:
        nv = sum(r.verified for _, r in checked)
        verdict += (f"{len(np.unique(feas_below[:, 0]))} triples are sampled-feasible below Kp*; the full checker "
                    f"verifies {nv} of them. ")
    if 0.02 in best_below:
        verdict += (f"The largest worst sampled margin of any grid design with Kp <= Kp* - 0.02 V/m is "
                    f"{best_below[0.02][0]:+.3f} dB (Kp* - 1 V/m: {best_below.get(1.0, (np.nan,))[0]:+.3f} dB; "
                    f"Kp* - 2 V/m: {best_below.get(2.0, (np.nan,))[0]:+.3f} dB), against a median margin change "
                    f"of {max(steps):.3f} dB between neighbouring grid points there. ")
    k05 = summary.get(0.05, (np.inf, None))[0]
    if np.isfinite(k05):
        verdict += (f"Relaxing the margin test by 0.05 dB lowers the smallest grid Kp only to {k05:.2f} V/m "
                    f"({k05 - kp_star:+.2f} V/m). ")
    if feas_polished:
        kps_ = [d["Kp"] for d in feas_polished]
        at_star = sum(1 for k in kps_ if abs(k - kp_star) <= 1e-3)
        verdict += (f"Local solves from the best grid designs of {len(polished)} distinct regions end at Kp "
                    f"{min(kps_):.4f}..{max(kps_):.4f} V/m: {at_star} at Kp*, "
                    f"{sum(1 for k in kps_ if k > kp_star + 1e-3)} at a worse local optimum, "
                    f"{sum(1 for d in feas_polished if d['Kp'] < kp_star - 1e-3)} below Kp* - 0.001 V/m. ")
    verdict += ("The scan covers Ki in [0, 60] V/(m s) of the tunable box's [0, 500] and Kp up to Kp* + 1 V/m "
                "(only Kp < Kp* matters for the question).")
    verdict_lines = [verdict]
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write("# Global optimality of the paper optimum: a grid scan\n\n")
        fh.write("Made by\n\n```\npython bench/scan_global.py " + " ".join(argv if argv is not None else sys.argv[1:])
                 + "\n```\n\n")
        fh.write((__doc__.split("Method\n------\n", 1)[1]).strip() + "\n\n")
        fh.write("## Result\n\n" + " ".join(verdict_lines) + "\n\n## Output\n\n```\n" + "\n".join(lines) + "\n```\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
