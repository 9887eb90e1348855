"""Error bars on a network's σ(ε): discretisation, network sampling and box size, against time (issue #23).

A network result has three sources of error besides the model itself:

* **discretisation** (p, h): one fixed network run at several NURBS degrees p and element lengths h
  (elements per unit fibre length 1/h); errors against the finest run, observed rates from three
  successive halvings of h (:func:`observed_rate`);
* **sampling** (N): σ(ε) differs from one random network to the next; the mean of N networks has a
  standard error s/√N, estimated by the bootstrap over the measured networks (:func:`bootstrap_sem`);
* **box size** (n_seeds): a small box has more of its fibres cut by the faces; the mean of a size against
  the mean of the largest size measured is its bias (:func:`box_bias`).

Box size at fixed density: ``n_seeds`` Voronoi seeds in a cube of side (n_seeds / ``DENSITY``)^(1/3)
(:func:`box_side`), ``DENSITY`` = 60 seeds per unit volume, the paper's ~300-fibre unit box
(``voronoi_network(60, seed)``, ``meshes/``).  Fibre lengths, radius (1e-3) and the generator's absolute
lengths (``short_edge``, ``min_length``, ``snap``) are those of the paper's networks at every size, so the
nominal stress σ/E = F/(A E) of two sizes is the same material quantity.

The quantities of one run (:func:`quantities`; σ̄ = (σ_xx + σ_yy)/2 on the pulled faces of a biaxial
test, divided by E): σ̄/E at the strains ``STRAINS``, the work W = ∫ σ̄/E dε over [0, max strain]
(trapezoidal over the steps; for BIAX, the fibres' stored energy per unit box volume over E plus the energy
the snap-throughs released), the membrane fraction of the fibre energy at the strains, the transition strain
(membrane fraction first above 1/2), and the path up to the first snap-through (its strain and W up to
it).  Times are CPU seconds of the run's process (``time.process_time``: the machine is shared), wall
seconds beside them.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .io import StepTable, read_csv

DENSITY = 60.0
"""Voronoi seeds per unit volume: the paper's networks (60 seeds in the unit box, ~300 fibres)."""
RADIUS = 1e-3
STRAINS = (0.1, 0.2, 0.3)
"""Strains at which σ̄/E and the membrane fraction are reported (absolute: 0.1 = 10 %)."""

KEYS = ("n_seeds", "seed", "degree", "h")
"""The columns that identify a run (:func:`run_all` resumes by them)."""


def _pct(a):
    return f"{int(round(100 * a))}"


def quantity_names(at=STRAINS):
    """Names of the columns :func:`quantities` returns, in order."""
    return ([f"sigma_{_pct(a)}" for a in at] + ["work"] + [f"membrane_{_pct(a)}" for a in at]
            + ["transition", "first_snap", "work_to_snap", "snaps"])


COLUMNS = list(KEYS) + ["box_side", "fibres", "dofs", "max_strain", "reached", "steps", "iterations",
                        "cpu_s", "wall_s", "error"] + quantity_names()
"""Columns of the run table (:func:`run_network`, :func:`run_all`)."""


def box_side(n_seeds, density=DENSITY):
    """Side of the cube that holds ``n_seeds`` Voronoi seeds at ``density`` seeds per unit volume."""
    return float((n_seeds / density) ** (1.0 / 3.0))


def make_network(n_seeds, seed, density=DENSITY):
    """``voronoi_network(n_seeds, seed)`` at z̄ = 3.4 in the cube [0, :func:`box_side`]³; ValueError when the
    generator cannot reach z̄ = 3.4 for this seed (small boxes, some seeds)."""
    from .network import voronoi_network
    s = box_side(n_seeds, density)
    return voronoi_network(int(n_seeds), int(seed), box=((0.0, 0.0, 0.0), (s, s, s)))


def good_seeds(n_seeds, count, density=DENSITY, start=1):
    """The first ``count`` seeds (from ``start`` on) whose network :func:`make_network` can build."""
    out, seed = [], start
    while len(out) < count:
        try:
            make_network(n_seeds, seed, density)
            out.append(seed)
        except ValueError:
            pass
        seed += 1
    return out


def trapezoid(x, y):
    """∫ y dx over the points (x, y) (1-D arrays of one length), trapezoidal rule."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def quantities(strain, sigma, frac_membrane, snap, at=STRAINS):
    """The quantities of one σ(ε) path (module docstring) as a dict {:func:`quantity_names`: value}.

    strain : (n,) the converged steps' strains, from 0; sigma : (n,) σ̄/E; frac_membrane : (n,) membrane
    share of the fibre energy (NaN at strain 0); snap : (n,) 1 where the step snapped through.  A strain
    beyond the path's last gives NaN; ``first_snap`` is NaN (and ``work_to_snap`` = W) without a snap.
    """
    from .boxload import transition_strain
    s, sig = np.asarray(strain, float), np.asarray(sigma, float)
    fm, sn = np.asarray(frac_membrane, float), np.asarray(snap, float) > 0
    out = {}
    for a in at:
        out[f"sigma_{_pct(a)}"] = float(np.interp(a, s, sig)) if a <= s[-1] * (1 + 1e-12) else math.nan
    out["work"] = trapezoid(s, sig)
    for a in at:
        ok = np.isfinite(fm)
        out[f"membrane_{_pct(a)}"] = float(np.interp(a, s[ok], fm[ok])) if a <= s[-1] * (1 + 1e-12) else math.nan
    tr = transition_strain(s, fm)
    out["transition"] = math.nan if tr is None else tr
    k = int(np.argmax(sn)) if sn.any() else len(s)
    out["first_snap"] = float(s[k]) if k < len(s) else math.nan
    out["work_to_snap"] = trapezoid(s[:k], sig[:k]) if k >= 2 else 0.0
    out["snaps"] = int(sn.sum())
    return out


def run_network(n_seeds, seed, degree, h, max_strain=0.3, n_steps=30, density=DENSITY, radius=RADIUS,
                out_dir=None, at=STRAINS):
    """One biaxial run (``run_box_test(nm, "BIAX", max_strain, n_steps, NewtonOptions.for_networks())``)
    of :func:`make_network` ``(n_seeds, seed, density)`` with fibres of degree p and element length h; the
    step table goes to ``out_dir/<n>_<seed>_p<p>_h<h>.csv`` if ``out_dir`` is given.  Returns the row dict
    (:data:`COLUMNS`): the setting, box side, fibres, DOFs, the strain reached, steps, Newton iterations,
    CPU and wall seconds (network generation and model set-up included), ``error`` (empty, or why the run
    stopped) and :func:`quantities` of the path reached (σ̄/E and membrane fraction at the strains ``at``)."""
    from .boxload import run_box_test
    from .junctions import build_model
    from .solvers import NewtonOptions
    c0, t0 = time.process_time(), time.perf_counter()
    net = make_network(n_seeds, seed, density)
    nm = build_model(net, radius=radius, degree=degree, h=h)
    name = f"n{n_seeds}_s{seed}_p{degree}_h{h:g}"
    run = run_box_test(nm, "BIAX", max_strain, n_steps, out_dir=out_dir, name=name,
                       options=NewtonOptions.for_networks(), progress=False, xdmf=False)
    sig = 0.5 * (run.column("sigma_x1_x_over_E") + run.column("sigma_y1_y_over_E"))
    strain = run.column("strain")
    row = dict(n_seeds=int(n_seeds), seed=int(seed), degree=int(degree), h=float(h),
               box_side=box_side(n_seeds, density), fibres=int(net.n_fibres), dofs=int(run.problem.n_dofs),
               max_strain=float(max_strain), reached=float(strain[-1]), steps=len(run.rows) - 1,
               iterations=int(sum(r["iterations"] for r in run.rows[1:])),
               cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0,
               error="" if run.error is None else str(run.error.get("message", "stopped"))[:200])
    row.update(quantities(strain, sig, run.column("frac_membrane"), run.column("snap"), at))
    run.problem.close()
    return row


def run_all(settings, path, out_dir=None, **kw):
    """Rows of :func:`run_network` for every setting (dicts with the :data:`KEYS`), in order.  ``path`` is
    the CSV of finished runs: a setting already in it is read back, not run again, and each new run's row
    is appended as soon as it ends (a stopped study loses only the run in progress).  ``kw`` go to
    :func:`run_network` (and must be the same on every call with this ``path``)."""
    path = Path(path)
    done = read_table(path) if path.exists() else []
    table = StepTable(path, COLUMNS)
    for row in done:
        table.append(row)
    have = {_key(r): r for r in done}
    rows = []
    for s in settings:
        k = _key(s)
        if k not in have:
            have[k] = run_network(*k, out_dir=out_dir, **kw)
            table.append(have[k])
        rows.append(have[k])
    return rows


def _key(row):
    return (int(row["n_seeds"]), int(row["seed"]), int(row["degree"]), round(float(row["h"]), 12))


def read_table(path):
    """The rows (list of dicts) of a run table written by :func:`run_all`."""
    cols = read_csv(path)
    n = len(next(iter(cols.values())))
    rows = [{c: (v[i].item() if hasattr(v[i], "item") else v[i]) for c, v in cols.items()} for i in range(n)]
    for r in rows:  # a column of empty messages reads as NaN
        r["error"] = r["error"] if isinstance(r["error"], str) else ""
    return rows


def select(rows, **match):
    """The rows whose columns equal ``match`` (floats to 1e-12), e.g. ``select(rows, n_seeds=15, degree=3)``."""
    return [r for r in rows if all(abs(float(r[k]) - float(v)) <= 1e-12 * max(1.0, abs(float(v)))
                                   for k, v in match.items())]


# ------------------------------------------------------------------------------------------------------------
# discretisation
# ------------------------------------------------------------------------------------------------------------

def relative_error(value, reference):
    """|value − reference| / |reference| (elementwise on arrays)."""
    v, r = np.asarray(value, float), np.asarray(reference, float)
    return np.abs(v - r) / np.abs(r)


def observed_rate(q_h, q_h2, q_h4):
    """Observed order r of a quantity from three runs at h, h/2, h/4 (no reference needed):
    r = log2(|q_h − q_h2| / |q_h2 − q_h4|); q ~ q* + c h^r gives r exactly.  Elementwise on arrays; +inf
    where the finer difference is exactly zero, NaN where both are (no rate to observe)."""
    a, b = np.abs(np.subtract(q_h, q_h2)), np.abs(np.subtract(q_h2, q_h4))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log2(a / b)


# ------------------------------------------------------------------------------------------------------------
# sampling and box size
# ------------------------------------------------------------------------------------------------------------

@dataclass
class Spread:
    """Seed-to-seed statistics of quantities over M networks.  mean, sd (ddof 1): (k,); n: M;
    rel_sd = sd / |mean|; sem(N) = sd / √N, the standard error of a mean of N networks."""

    mean: np.ndarray
    sd: np.ndarray
    n: int

    @property
    def rel_sd(self):
        return self.sd / np.abs(self.mean)

    def sem(self, N):
        return self.sd / math.sqrt(N)


def spread(samples):
    """:class:`Spread` of ``samples`` (M, k) (rows: networks, columns: quantities; M ≥ 2)."""
    x = np.atleast_2d(np.asarray(samples, float))
    if x.shape[0] < 2:
        raise ValueError(f"a spread needs at least 2 samples, got {x.shape[0]}")
    return Spread(x.mean(axis=0), x.std(axis=0, ddof=1), x.shape[0])


def bootstrap_sem(samples, N, n_boot=4000, rng=None):
    """Bootstrap standard error of the mean of N networks: the standard deviation over ``n_boot``
    resamples of the mean of N rows drawn with replacement from ``samples`` (M, k).  Returns (k,).
    For N = M this is the ordinary bootstrap standard error, ≈ sd √((M − 1)/M) / √M."""
    x = np.atleast_2d(np.asarray(samples, float))
    if x.shape[0] < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"bootstrap_sem needs at least 2 finite samples, got {x.shape[0]} rows"
                         + ("" if np.all(np.isfinite(x)) else " with NaN or inf"))
    for name, v in (("N", N), ("n_boot", n_boot)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "N" else 2):
            raise ValueError(f"{name} must be an integer >= {1 if name == 'N' else 2}, got {v!r}")
    rng = np.random.default_rng(0) if rng is None else rng
    idx = rng.integers(0, x.shape[0], size=(int(n_boot), int(N)))
    return x[idx].mean(axis=1).std(axis=0, ddof=1)


def box_bias(mean, sem, mean_ref, sem_ref):
    """Relative bias of a box size's mean against the reference (largest) size and its standard error:
    (b, se_b) with b = mean / mean_ref − 1 and se_b from the two means' standard errors (independent
    networks, first order).  Elementwise on arrays."""
    m, r = np.asarray(mean, float), np.asarray(mean_ref, float)
    b = m / r - 1.0
    se = np.abs(m / r) * np.sqrt((np.asarray(sem, float) / m) ** 2 + (np.asarray(sem_ref, float) / r) ** 2)
    return b, se


# ------------------------------------------------------------------------------------------------------------
# the budget: cheapest combination for a tolerance
# ------------------------------------------------------------------------------------------------------------

@dataclass
class Choice:
    """One study design: fibres of degree p and element length h, N networks of ``n_seeds`` seeds.
    Relative errors (1 standard error for the sampling part): disc, sampling, box; total = their root sum
    of squares; time: N × the CPU seconds of one run (model of :func:`choices`)."""

    degree: int
    h: float
    N: int
    n_seeds: int
    disc: float
    sampling: float
    box: float
    time: float

    @property
    def total(self):
        return math.sqrt(self.disc ** 2 + self.sampling ** 2 + self.box ** 2)


def choices(disc, size, base_size, Ns=range(1, 10001)):
    """Every design of the measured tables, with its error and time.

    disc : {(p, h): (relative error, CPU s of one run at the base size)} — the discretisation study;
    size : {n_seeds: (relative sd of one network, relative box error, CPU s of one run at the base
        discretisation)}; the box error is what the study may leave to the box size, e.g. |bias| + its
        standard error (:func:`box_bias`);
    base_size : the n_seeds at which the discretisation table was measured, so that a run of (p, h) at
        n_seeds costs t_disc(p, h) × t_size(n) / t_size(base_size) (:func:`run_time`);
    Ns : the numbers of networks to consider.
    """
    out = []
    for (p, h), (e_d, _) in disc.items():
        for n, (rel_sd, bias, _) in size.items():
            t = run_time(disc, size, p, h, n, base_size)
            out += [Choice(p, h, N, n, e_d, rel_sd / math.sqrt(N), bias, N * t) for N in Ns]
    return out


def run_time(disc, size, p, h, n_seeds, base_size):
    """CPU seconds of one run of (p, h) at ``n_seeds``: the discretisation table's time scaled by the size
    table's ratio t(n_seeds)/t(base_size) (separable: cost per DOF-iteration and iterations per run
    assumed the same across sizes)."""
    return disc[(p, h)][1] * size[n_seeds][2] / size[base_size][2]


def cheapest(designs, tolerances=(0.1, 0.05, 0.01)):
    """{tolerance: the :class:`Choice` of least time with total ≤ tolerance, or None}."""
    out = {}
    for tol in tolerances:
        ok = [c for c in designs if c.total <= tol]
        out[tol] = min(ok, key=lambda c: c.time) if ok else None
    return out
