"""Network study: what accuracy costs for σ(ε) of a fibre network
==================================================================

Issue #23.  A planner of a network study chooses the fibre discretisation (degree p, element length h),
the number N of random networks to average and the size of the box.  Each choice leaves an error in the
mean biaxial stress σ̄(ε)/E = (σ_xx + σ_yy)/(2E) and costs time.  This demo measures the three errors
and the cost of a run (``isofin_fx.network_study``), then picks the cheapest design for 10 %, 5 % and 1 %.

Set-up
------
Voronoi networks at the paper's density (60 seeds per unit volume, z̄ = 3.4, r = 1e-3, straight fibres),
a cube of side (n_seeds/60)^(1/3); BIAX to 30 % strain in 30 increments (the paper goes to 50 % in 100:
the budget of one study on a shared 2-core machine), ``NewtonOptions.for_networks()``.

1. **Discretisation**: the 15-seed network of seed 1 (43 fibres) at p = 3, 4, 5 and h = 0.1, 0.05,
   0.025, 0.0125; errors against p = 5, h = 0.0125; observed orders from three successive h.  Three more
   15-seed networks at every p and h: the error of their mean (snap-throughs make single values scatter).
2. **Sampling**: 24 networks of 15 seeds (p = 3, h = 0.05): their spread and the bootstrap standard
   error of the mean of N networks.
3. **Box size**: 15, 30, 60 and 120 seeds (~40, ~120, ~300, ~650 fibres; 24, 12, 12 and 4 networks,
   p = 3, h = 0.05): mean, spread and bias against size.
4. **The paper's choice** (p = 5, h = 0.025, 60 seeds): one run, for its time.

Output (``--out``, default ``out/network_study``)
------------------------------------------------
``runs.csv`` (one row per finished run: setting, DOFs, iterations, CPU and wall time, quantities; written
as each run ends, and read back by a new start, which runs only what is missing), ``steps/`` (each run's
step table), ``discretisation.csv``, ``rates.csv``, ``discretisation_mean.csv``, ``rates_mean.csv``,
``sampling.csv``, ``box_size.csv``, ``cheapest.csv``, ``cheapest_by_size.csv``, ``network_study.png`` and
``summary.json``.  How to read them: ``docs/network_study.md``.

Run it with ``NUMBA_NUM_THREADS=1 python demos/demo_network_study.py`` (part of ``make study``; about
40 min of CPU; ``--no-run`` analyses what ``runs.csv`` holds).
"""
import argparse
import time
from pathlib import Path

from isofin_fx import network_study as ns

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/network_study"), help="output directory")
parser.add_argument("--no-run", action="store_true", help="analyse the finished runs in runs.csv only")
args = parser.parse_args()
t_start = time.perf_counter()

DISC_NET, P, H = (15, 1), (3, 4, 5), (0.1, 0.05, 0.025, 0.0125)
DISC_MORE = 3  # three more networks of 15 seeds at every p and h: the error of the ensemble mean
BASE = (3, 0.05)  # the sampling and box-size discretisation
SIZES = {15: 24, 30: 12, 60: 12, 120: 4}  # n_seeds: networks
PAPER = (60, 5, 0.025)


def setting(n, seed, p, h):
    return dict(n_seeds=n, seed=seed, degree=p, h=h)


seeds = {n: ns.good_seeds(n, m) for n, m in SIZES.items()}
disc_seeds = [DISC_NET[1]] + [s for s in seeds[DISC_NET[0]] if s != DISC_NET[1]][:DISC_MORE]
# the order puts a first, coarse answer to every question before the refinements (runs.csv keeps each run)
plan = ([setting(*DISC_NET, p, h) for p in P for h in H[:3]]
        + [setting(15, s, *BASE) for s in seeds[15][:12]]
        + [setting(30, s, *BASE) for s in seeds[30][:6]]
        + [setting(*DISC_NET, p, H[3]) for p in P]
        + [setting(60, s, *BASE) for s in seeds[60][:4]]
        + [setting(PAPER[0], seeds[60][0], *PAPER[1:])]
        + [setting(DISC_NET[0], s, p, h) for s in disc_seeds[1:] for p in P for h in H]
        + [setting(n, s, *BASE) for n in (15, 30, 60) for s in seeds[n]]
        + [setting(120, s, *BASE) for s in seeds[120]])
if not args.no_run:
    ns.run_all(plan, args.out / "runs.csv", out_dir=args.out / "steps")
rows = [r for r in ns.read_table(args.out / "runs.csv") if abs(r["reached"] - r["max_strain"]) < 1e-12]

import math  # noqa: E402

import numpy as np  # noqa: E402

from isofin_fx import report  # noqa: E402
from isofin_fx.io import write_json  # noqa: E402
from isofin_fx.study import fit_rate  # noqa: E402

SIG = [f"sigma_{int(round(100 * a))}" for a in ns.STRAINS]
Q = ns.quantity_names()[:-1]  # every quantity but the snap count
summary = dict(strains=ns.STRAINS, density=ns.DENSITY, radius=ns.RADIUS, base=BASE, sizes=SIZES, seeds=seeds)

# ---------------------------------------------------------------------------------------------------------
# 1. discretisation: errors against the finest run, observed orders
disc_rows = sorted(ns.select(rows, n_seeds=DISC_NET[0], seed=DISC_NET[1]), key=lambda r: (r["degree"], -r["h"]))
ref = next((r for r in disc_rows if r["degree"] == P[-1] and r["h"] == H[-1]), None)
disc_table, rates, disc = [], [], {}
if ref is not None:
    for r in disc_rows:
        err = {q: float(ns.relative_error(r[q], ref[q])) for q in Q}
        e_sig = max(err[q] for q in SIG)
        disc_table.append(dict(degree=r["degree"], h=r["h"], dofs=r["dofs"], iterations=r["iterations"],
                               snaps=r["snaps"], cpu_s=r["cpu_s"], sigma_error=e_sig,
                               **{f"err_{q}": err[q] for q in Q}))
        if r is not ref:
            disc[(r["degree"], r["h"])] = (e_sig, r["cpu_s"])
    disc[(ref["degree"], ref["h"])] = (0.0, ref["cpu_s"])  # the reference: its own error unknown (< the next)
    report.write_table(args.out / "discretisation.csv", list(disc_table[0]), disc_table)
    for p in P:
        by_h = {r["h"]: r for r in disc_rows if r["degree"] == p}
        for q in Q + ["sigma_error"]:
            row = dict(degree=p, quantity=q)
            for k in range(len(H) - 2):
                if all(h in by_h for h in H[k:k + 3]) and q != "sigma_error":
                    row[f"observed_{H[k]:g}"] = float(ns.observed_rate(*(by_h[h][q] for h in H[k:k + 3])))
            d = [t for t in disc_table if t["degree"] == p and not (p == P[-1] and t["h"] == H[-1])]
            e = [t["sigma_error" if q == "sigma_error" else f"err_{q}"] for t in d]
            row["fitted_vs_reference"], row["points"] = fit_rate([1 / t["h"] for t in d], e, window=(1e-12, 1.0))
            rates.append(row)
    rate_cols = ["degree", "quantity"] + [f"observed_{h:g}" for h in H[:-2]] + ["fitted_vs_reference", "points"]
    report.write_table(args.out / "rates.csv", rate_cols, rates)
    print("discretisation (network 15 seeds, seed 1; errors vs p = 5, h = 0.0125)")
    print(f"  {'p':>2}{'h':>8}{'DOFs':>7}{'snaps':>6}{'CPU s':>8}  "
          + "".join(f"{q:>13}" for q in SIG + ["work", "transition"]))
    for t in disc_table:
        print(f"  {t['degree']:2d}{t['h']:8.4f}{t['dofs']:7d}{t['snaps']:6d}{t['cpu_s']:8.1f}  "
              + "".join(f"{t[f'err_{q}']:13.2e}" for q in SIG + ["work", "transition"]))
    summary["discretisation"] = dict(reference=dict(degree=P[-1], h=H[-1]), table=disc_table, rates=rates)

# the mean over the discretisation networks: errors of the ensemble mean (the snap-throughs' scatter
# averages out, the systematic part stays)
ens_table = []
for p in P:
    for h in H:
        rs = [next(iter(ns.select(rows, n_seeds=DISC_NET[0], seed=s, degree=p, h=h)), None) for s in disc_seeds]
        rr = [next(iter(ns.select(rows, n_seeds=DISC_NET[0], seed=s, degree=P[-1], h=H[-1])), None)
              for s in disc_seeds]
        if None in rs or None in rr or (p, h) == (P[-1], H[-1]):
            continue
        d = np.array([[a[q] / b[q] - 1.0 for q in SIG + ["work"]] for a, b in zip(rs, rr)])
        m = np.array([[a[q] for q in SIG + ["work"]] for a in rs]).mean(axis=0)
        mr = np.array([[b[q] for q in SIG + ["work"]] for b in rr]).mean(axis=0)
        ens_table.append(dict(degree=p, h=h, networks=len(rs), cpu_s=float(np.mean([a["cpu_s"] for a in rs])),
                              **{f"mean_{q}": m[j] for j, q in enumerate(SIG + ["work"])},
                              sigma_error=float(np.abs(m[:-1] / mr[:-1] - 1).max()),
                              work_error=float(abs(m[-1] / mr[-1] - 1)),
                              single_sigma_error_rms=float(np.sqrt((d[:, :-1] ** 2).mean())),
                              single_sigma_error_max=float(np.abs(d[:, :-1]).max())))
if ens_table:
    report.write_table(args.out / "discretisation_mean.csv", list(ens_table[0]), ens_table)
    print(f"\nmean over {len(disc_seeds)} networks of 15 seeds (errors vs p = 5, h = 0.0125)")
    for t in ens_table:
        print(f"  p = {t['degree']}, h = {t['h']:<7g} σ̄ of the mean {100 * t['sigma_error']:.2f} %, "
              f"W {100 * t['work_error']:.2f} %; single networks rms {100 * t['single_sigma_error_rms']:.2f} %, "
              f"max {100 * t['single_sigma_error_max']:.2f} %")
    ens_rates = []
    for p in P:  # observed orders of the ensemble mean from h, h/2, h/4 (the reference run not needed)
        by_h = {t["h"]: t for t in ens_table if t["degree"] == p}
        for k in range(len(H) - 2):
            if all(h in by_h for h in H[k:k + 3]):
                r = {q: float(ns.observed_rate(*(by_h[h][f"mean_{q}"] for h in H[k:k + 3]))) for q in SIG + ["work"]}
                ens_rates.append(dict(degree=p, h=H[k], **r))
                print(f"  observed order of the mean, p = {p}, h = {H[k]:g} … {H[k + 2]:g}: "
                      + ", ".join(f"{q} {v:.2f}" for q, v in r.items()))
    for p in P:  # least-squares order of the single networks' rms error (against the reference run)
        d = [t for t in ens_table if t["degree"] == p]
        r, n = fit_rate([1 / t["h"] for t in d], [t["single_sigma_error_rms"] for t in d], window=(1e-12, 1.0))
        ens_rates.append(dict(degree=p, h=d[0]["h"], single_rms_fitted=r, points=n))
        print(f"  p = {p}: rms error of single networks ~ h^{r:.2f} ({n} points)")
    if ens_rates:
        report.write_table(args.out / "rates_mean.csv", ["degree", "h"] + SIG + ["work", "single_rms_fitted", "points"],
                           ens_rates)
    summary["discretisation_mean"] = dict(table=ens_table, rates=ens_rates)
    if len(ens_table) == len(P) * len(H) - 1:
        # the design table uses the single networks' rms error: robust (the mean of 4 networks is dominated
        # by the stiffest) and an upper bound of the mean's (its random part averages down with N)
        disc = {(t["degree"], t["h"]): (t["single_sigma_error_rms"], t["cpu_s"]) for t in ens_table}
        refs = [ns.select(rows, n_seeds=DISC_NET[0], seed=s, degree=P[-1], h=H[-1])[0] for s in disc_seeds]
        disc[(P[-1], H[-1])] = (0.0, float(np.mean([r["cpu_s"] for r in refs])))

# ---------------------------------------------------------------------------------------------------------
# 2. sampling and 3. box size (p = 3, h = 0.05)
QS = SIG + ["work", "membrane_10", "transition"]
stats, size, samp_table, box_table = {}, {}, [], []
for n in SIZES:
    rs = ns.select(rows, n_seeds=n, degree=BASE[0], h=BASE[1])
    rs = [r for r in rs if r["seed"] in seeds[n]]
    if len(rs) >= 2:
        x = np.array([[r[q] for q in QS] for r in rs])
        stats[n] = (ns.spread(x), x, float(np.mean([r["cpu_s"] for r in rs])),
                    float(np.mean([r["fibres"] for r in rs])))
big = max(stats) if stats else None
for n, (sp, x, t, fib) in stats.items():
    bias, se = ns.box_bias(sp.mean, sp.sem(sp.n), stats[big][0].mean, stats[big][0].sem(stats[big][0].n))
    k = len(SIG)
    # the box error a design may leave: |bias| + 1 standard error (the bias itself is not resolved where
    # its standard error exceeds it); 0 for the largest box, the reference (assumed representative)
    size[n] = (float(sp.rel_sd[:k].max()), 0.0 if n == big else float((np.abs(bias[:k]) + se[:k]).max()), t)
    box_table.append(dict(n_seeds=n, box_side=ns.box_side(n), networks=sp.n, fibres=fib, cpu_s=t,
                          **{f"mean_{q}": sp.mean[j] for j, q in enumerate(QS)},
                          **{f"rel_sd_{q}": sp.rel_sd[j] for j, q in enumerate(QS)},
                          **{f"bias_{q}": bias[j] for j, q in enumerate(QS)},
                          **{f"bias_se_{q}": se[j] for j, q in enumerate(QS)},
                          # the spread of ln σ̄: the relative standard error of a geometric mean is sd/√N
                          **{f"sd_ln_{q}": float(np.log(x[:, j]).std(ddof=1)) for j, q in enumerate(SIG)}))
    for N in range(1, sp.n + 1):
        boot = ns.bootstrap_sem(x, N) / np.abs(sp.mean)
        samp_table.append(dict(n_seeds=n, N=N, time_cpu_s=N * t,
                               **{f"boot_rel_sem_{q}": boot[j] for j, q in enumerate(QS)},
                               **{f"rel_sem_{q}": sp.rel_sd[j] / math.sqrt(N) for j, q in enumerate(QS)}))
if stats:
    report.write_table(args.out / "box_size.csv", list(box_table[0]), box_table)
    report.write_table(args.out / "sampling.csv", list(samp_table[0]), samp_table)
    print(f"\nsampling and box size (p = {BASE[0]}, h = {BASE[1]}; relative sd of one network, bias vs "
          f"{big} seeds ± its standard error)")
    for b in box_table:
        print(f"  {b['n_seeds']:3d} seeds, {b['networks']:2d} networks, {b['fibres']:5.0f} fibres, "
              f"{b['cpu_s']:6.1f} CPU s/run: "
              + "  ".join(f"{q} {b[f'mean_{q}']:.3e} sd {100 * b[f'rel_sd_{q}']:.0f}% bias "
                          f"{100 * b[f'bias_{q}']:+.0f}±{100 * b[f'bias_se_{q}']:.0f}% sd(ln) {b[f'sd_ln_{q}']:.2f}"
                          for q in SIG))
    summary["box_size"], summary["sampling"] = box_table, samp_table

# ---------------------------------------------------------------------------------------------------------
# 4. the cheapest design per tolerance, and the paper's
paper = next(iter(ns.select(rows, n_seeds=PAPER[0], degree=PAPER[1], h=PAPER[2])), None)
cheap_rows, designs = [], []
if disc and DISC_NET[0] in size:
    designs = ns.choices(disc, size, DISC_NET[0])
    picks = ns.cheapest(designs)
    pp = [c for c in designs if (c.degree, c.h, c.N, c.n_seeds) == (PAPER[1], PAPER[2], 3, PAPER[0])]
    for label, c in list(picks.items()) + [("paper", pp[0] if pp else None)]:
        if c is None:
            cheap_rows.append(dict(target=label))
            continue
        t_meas = 3 * paper["cpu_s"] if label == "paper" and paper else None
        cheap_rows.append(dict(target=label, degree=c.degree, h=c.h, N=c.N, n_seeds=c.n_seeds, disc=c.disc,
                               sampling=c.sampling, box=c.box, total=c.total, cpu_s=c.time,
                               cpu_s_measured=t_meas))
    report.write_table(args.out / "cheapest.csv", ["target", "degree", "h", "N", "n_seeds", "disc", "sampling",
                                                   "box", "total", "cpu_s", "cpu_s_measured"], cheap_rows)
    print("\ncheapest design for σ̄(ε) at 10/20/30 % (errors relative; sampling = 1 standard error)")
    for c in cheap_rows:
        if "degree" not in c:
            print(f"  {c['target']}: not reached")
            continue
        print(f"  {str(c['target']):>6}: p = {c['degree']}, h = {c['h']:g}, N = {c['N']:3d}, {c['n_seeds']} seeds: "
              f"disc {100 * c['disc']:.2g}%, sampling {100 * c['sampling']:.2g}%, box {100 * c['box']:.2g}% "
              f"-> {100 * c['total']:.2g}% in {c['cpu_s']:.0f} CPU s"
              + (f" (measured {c['cpu_s_measured']:.0f} s)" if c.get("cpu_s_measured") else ""))
    summary["cheapest"] = cheap_rows
    # per box size, with its bias left out (as if that size were representative): discretisation and
    # sampling only
    by_size = []
    for n, (rel_sd, _, t) in size.items():
        table = {DISC_NET[0]: size[DISC_NET[0]], n: (rel_sd, 0.0, t)}  # the base size sets the time ratio
        picks_n = ns.cheapest([d for d in ns.choices(disc, table, DISC_NET[0]) if d.n_seeds == n])
        for tol, c in picks_n.items():
            by_size.append(dict(n_seeds=n, target=tol, **({} if c is None else dict(
                degree=c.degree, h=c.h, N=c.N, disc=c.disc, sampling=c.sampling, total=c.total, cpu_s=c.time))))
    report.write_table(args.out / "cheapest_by_size.csv", ["n_seeds", "target", "degree", "h", "N", "disc",
                                                           "sampling", "total", "cpu_s"], by_size)
    print("\nper box size, its bias left out (discretisation and sampling only)")
    for c in by_size:
        print(f"  {c['n_seeds']:4d} seeds, {100 * c['target']:g} %: " + ("not reached" if "N" not in c else
              f"p = {c['degree']}, h = {c['h']:g}, N = {c['N']}: {100 * c['total']:.2g}% in {c['cpu_s']:.0f} CPU s"))
    summary["cheapest_by_size"] = by_size
if paper:
    summary["paper_run"] = paper

# ---------------------------------------------------------------------------------------------------------
# the picture: error against CPU time for each source, and the designs
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

fig = Figure(figsize=(11, 8.5), dpi=90)
FigureCanvasAgg(fig)
axes = [fig.add_subplot(2, 2, k + 1) for k in range(4)]
ax = axes[0]
for k, p in enumerate(P):
    d = [t for t in disc_table if t["degree"] == p and t["sigma_error"] > 0]
    ax.loglog([t["cpu_s"] for t in d], [t["sigma_error"] for t in d], "o-", color=f"C{k}", label=f"p = {p}, seed 1")
    d = [t for t in ens_table if t["degree"] == p]
    if d:
        ax.loglog([t["cpu_s"] for t in d], [t["single_sigma_error_rms"] for t in d], "s--", mfc="none", color=f"C{k}",
                  label=f"p = {p}, rms over {d[0]['networks']} networks")
ax.set_title("discretisation: max rel. error of σ̄/E at 10/20/30 %\n"
             "(15 seeds, h = 0.1 … 0.0125, vs p = 5, h = 0.0125)",
             fontsize=9)
ax.set_xlabel("CPU s of one run")
ax = axes[1]
for n, (sp, x, t, fib) in stats.items():
    tab = [s for s in samp_table if s["n_seeds"] == n]
    e = [max(s[f"boot_rel_sem_{q}"] for q in SIG) for s in tab]
    ax.loglog([s["time_cpu_s"] for s in tab], e, "o", label=f"{n} seeds ({fib:.0f} fibres): bootstrap")
    Ns = np.arange(1, 101)
    ax.loglog(Ns * t, size[n][0] / np.sqrt(Ns), "-", lw=0.8, label=f"sd/√N, sd = {100 * size[n][0]:.0f} %")
ax.set_title("sampling: rel. standard error of the mean of N networks\n(max over 10/20/30 %)", fontsize=9)
ax.set_xlabel("CPU s of N runs (p = 3, h = 0.05)")
ax = axes[2]
for j, q in enumerate(SIG):
    bt = [b for b in box_table if b["n_seeds"] != big]
    ax.errorbar([b["cpu_s"] * (1 + 0.04 * j) for b in bt], [abs(b[f"bias_{q}"]) for b in bt],
                yerr=[b[f"bias_se_{q}"] for b in bt], fmt="s", capsize=3, label=f"|bias| ± 1 s.e., σ̄ at {q[6:]} %")
    ax.loglog([b["cpu_s"] for b in box_table], [b[f"rel_sd_{q}"] for b in box_table], "o:", lw=0.8,
              label=f"sd of one network, σ̄ at {q[6:]} %")
for b in box_table:
    ax.annotate(f"{b['n_seeds']} seeds", (b["cpu_s"], b[f"rel_sd_{SIG[0]}"]), fontsize=7)
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_title(f"box size: bias of the mean vs {big} seeds, and spread", fontsize=9)
ax.set_xlabel("CPU s of one run (p = 3, h = 0.05)")
ax = axes[3]
if designs:
    tt = np.array([c.time for c in designs])
    ee = np.array([c.total for c in designs])
    ax.loglog(tt, ee, ".", color="0.8", ms=2, label="all designs (p, h, N, size)")
    for c in cheap_rows:
        if "degree" in c:
            paper_pt = c["target"] == "paper"
            ax.loglog([c["cpu_s"]], [c["total"]], "*" if paper_pt else "o", ms=12 if paper_pt else 7,
                      label=("paper: p = 5, h = 0.025, N = 3, 60 seeds" if paper_pt else
                             f"≤ {100 * c['target']:g} %: p = {c['degree']}, h = {c['h']:g}, N = {c['N']}, "
                             f"{c['n_seeds']} seeds"))
    ax.set_ylim(1e-3, 3)
ax.set_title("total error (root sum of squares) against CPU time", fontsize=9)
ax.set_xlabel("CPU s of the study")
for ax in axes:
    ax.set_ylabel("relative error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
fig.suptitle("isofin-fx: what accuracy costs for σ(ε) of a network (BIAX to 30 %, z̄ = 3.4, r = 1e-3)", fontsize=10)
fig.tight_layout()
fig.savefig(str(args.out / "network_study.png"))
summary["wall_time_s"] = time.perf_counter() - t_start
write_json(args.out / "summary.json", summary)
print(f"\nwrote {args.out}/: runs.csv, discretisation.csv, rates.csv, discretisation_mean.csv, rates_mean.csv, "
      f"sampling.csv, box_size.csv, cheapest.csv, cheapest_by_size.csv, "
      f"network_study.png, summary.json ({time.perf_counter() - t_start:.0f} s)")
