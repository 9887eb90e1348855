"""Work-precision studies: what accuracy costs in time.

A *case* is a benchmark with a known answer (benchmarks.md), run at a discretisation (degree p, elements)
and solver setting (Gauss points per span, load steps, Newton options); each run gives a :class:`Sample`:
the relative error of one quantity against its reference, DOFs, Newton iterations and the wall time split
into element kernels, assembly and linear solves (``Problem.timings``).

=============  ===========================================  ==============================================
case           quantity                                     reference
=============  ===========================================  ==============================================
``mainspring`` tip position at the full circle (r/L = 1e-3,  :func:`~isofin_fx.benchmarks.mainspring_exact`
               8 steps); error max|Δx| / L                  (this model's exact solution) [A]
``bend45``     tip displacement at P = 600 (6 steps);       ``BEND45_CONTINUUM`` [C] (4–5 digits), or a
               error ‖Δu‖ / ‖u_ref‖                         fine-mesh value (``reference=``)
``undulated``  initial slope d(F/EA)/d(δ/L) of the planar   quadrature of the same curve
               fibre (C = 0.1, one period, r = 1e-3)        (:func:`~isofin_fx.benchmarks.undulated_initial_slope`)
``network``    σ_xx/E at 10 % biaxial strain of a small     a fine discretisation (``reference=``)
               Voronoi network (straight fibres, r = 1e-3)
=============  ===========================================  ==============================================

For the network, ``n_elements`` is the number of elements per unit fibre length (h = 1/n_elements).
:func:`sweep` runs a (p, n) grid, :func:`fit_rates` fits the h-convergence rate per degree, :func:`cheapest`
picks the fastest setting reaching each tolerance, :func:`knobs` varies one solver setting at a time.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import benchmarks as B
from .solvers import NewtonOptions

CASES = ("mainspring", "bend45", "undulated", "network")
TOLERANCES = (1e-2, 1e-4, 1e-6)

NETWORK = dict(n_seeds=15, seed=1, radius=1e-3, strain=0.1, n_steps=10)
"""The network case: ``network.voronoi_network(15, 1)`` (49 fibres), BIAX to 10 % in 10 steps."""


@dataclass
class Sample:
    """One run: setting, result and cost.  Times in seconds; ``t_other`` is the rest of ``t_total``
    (problem set-up, Newton bookkeeping, Python); ``error`` is relative (see the module table), NaN if
    the run failed.  ``iterations``: Newton iterations of the converged steps; ``solves``: linear solves,
    failed attempts (cut-backs) included."""

    case: str
    degree: int
    n_elements: int
    dofs: int
    value: np.ndarray
    reference: np.ndarray
    error: float
    iterations: int
    solves: int
    t_total: float
    t_kernel: float
    t_assembly: float
    t_solve: float
    n_gauss: int = None
    n_steps: int = None
    rtol: float = None
    free_stretch: bool = True
    knob: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def t_other(self):
        return self.t_total - self.t_kernel - self.t_assembly - self.t_solve

    def row(self):
        """Flat dict of the scalar fields (a CSV row)."""
        d = {k: v for k, v in dataclasses.asdict(self).items() if k not in ("value", "reference", "extra")}
        d["t_other"] = self.t_other
        d.update(self.extra)
        return d


COLUMNS = ["case", "knob", "degree", "n_elements", "n_gauss", "n_steps", "rtol", "free_stretch", "dofs",
           "error", "iterations", "solves", "t_total", "t_kernel", "t_assembly", "t_solve", "t_other"]
"""CSV columns of :meth:`Sample.row` (without ``extra``)."""


def _relative(value, reference, scale=None):
    value, reference = np.atleast_1d(np.asarray(value, float)), np.atleast_1d(np.asarray(reference, float))
    return float(np.linalg.norm(value - reference) / (np.linalg.norm(reference) if scale is None else scale))


def _network_model(degree, n_elements):
    from .junctions import build_model
    from .network import voronoi_network
    net = voronoi_network(NETWORK["n_seeds"], NETWORK["seed"])
    return build_model(net, radius=NETWORK["radius"], degree=degree, h=1.0 / n_elements)


def _run_network(degree, n_elements, n_gauss, n_steps, options):
    import time

    from .boxload import run_box_test
    if n_gauss is not None:
        raise ValueError("the network case takes no n_gauss (build_model sets the Gauss rule)")
    t0 = time.perf_counter()
    nm = _network_model(degree, n_elements)
    opt = options or NewtonOptions.for_networks()
    run = run_box_test(nm, "BIAX", NETWORK["strain"], n_steps or NETWORK["n_steps"], options=opt,
                       progress=False, xdmf=False)
    ok = run.error is None and abs(run.rows[-1]["strain"] - NETWORK["strain"]) <= 1e-12
    return dict(value=[run.rows[-1]["sigma_x1_x_over_E"] if ok else np.nan], dofs=run.problem.n_dofs,
                iterations=[r.iterations for r in run.results[1:]], seconds=time.perf_counter() - t0,
                problem=run.problem)


def run_case(case, degree, n_elements, n_gauss=None, n_steps=None, options=None, free_stretch=True,
             reference=None, knob=""):
    """Run ``case`` (see the module table) once and return its :class:`Sample`.

    degree, n_elements : p and elements per patch (network: per unit length); n_gauss : Gauss points per
    span (None: p + 1); n_steps : load steps (None: the benchmark's default); options : Newton options
    (``solvers.NewtonOptions``; network: ``NewtonOptions.for_networks``); free_stretch : clamp with free axial
    strain (mainspring, bend45; ``Scene.clamp``); reference : overrides the case's reference value.
    """
    steps = dict(mainspring=8, bend45=6)
    if case == "mainspring":
        r = B.run_mainspring(n_steps=n_steps or steps[case], options=options, n_gauss=n_gauss, degree=degree,
                             n_elements=n_elements, free_stretch=free_stretch)
        value, ref, scale = r["rows"][-1]["tip"], r["rows"][-1]["exact"], 1.0  # L = 1
        err = float(np.abs(np.subtract(value, reference if reference is not None else ref)).max() / scale)
    elif case == "bend45":
        r = B.run_bend45(n_steps=n_steps or steps[case], options=options, n_gauss=n_gauss, degree=degree,
                         n_elements=n_elements, free_stretch=free_stretch)
        value, ref = r["tip_displacement"], B.BEND45_CONTINUUM
    elif case == "undulated":
        if n_steps is not None or options is not None:
            raise ValueError("the undulated case is a linear solve: no n_steps or options")
        r = B.run_undulated_slope(B.undulated_curve(degree=degree, n_elements=n_elements), n_gauss=n_gauss)
        value, ref = r["initial_slope"], r["initial_slope_exact"]
    elif case == "network":
        r = _run_network(degree, n_elements, n_gauss, n_steps, options)
        value, ref = r["value"], [np.nan]
    else:
        raise ValueError(f"unknown case {case!r}; expected one of {CASES}")
    ref = np.atleast_1d(np.asarray(ref if reference is None else reference, float))
    if case != "mainspring":
        err = _relative(value, ref)
    t = r["problem"].timings
    rtol = getattr(options or NewtonOptions(), "rtol", None)
    return Sample(case, int(degree), int(n_elements), int(r["dofs"]), np.atleast_1d(np.asarray(value, float)),
                  ref, err, int(sum(r["iterations"])), int(t["solves"]), float(r["seconds"]), t["kernel"], t["assembly"],
                  t["solve"], n_gauss, n_steps, rtol, free_stretch, knob)


def with_reference(samples, reference):
    """The samples with their errors recomputed against ``reference`` (same norm as :func:`run_case`)."""
    out = []
    for s in samples:
        ref = np.atleast_1d(np.asarray(reference, float))
        err = float(np.abs(s.value - ref).max()) if s.case == "mainspring" else _relative(s.value, ref)
        out.append(dataclasses.replace(s, reference=ref, error=err))
    return out


def best_of(case, degree, n_elements, repeats=1, **kw):
    """The fastest of ``repeats`` runs of :func:`run_case` (the machine may be shared); a run that fails
    (ConvergenceError, FloatingPointError) gives a sample with error NaN and its time."""
    import time

    from .solvers import ConvergenceError
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            s = run_case(case, degree, n_elements, **kw)
        except (ConvergenceError, FloatingPointError):
            nan = np.array([np.nan])
            s = Sample(case, degree, n_elements, 0, nan, nan, np.nan, 0, 0, time.perf_counter() - t0, np.nan, np.nan,
                       np.nan, kw.get("n_gauss"), kw.get("n_steps"), None, kw.get("free_stretch", True),
                       kw.get("knob", ""))
        best = s if best is None or s.t_total < best.t_total else best
    return best


def sweep(case, degrees, elements, repeats=1, warmup=True, **kw):
    """:func:`best_of` over every (p, n) of ``degrees`` × ``elements`` (a list, or a dict {p: list}); with
    ``warmup`` the first setting runs once more before, so that no sample pays for loading the numba
    kernels.  ``kw`` go to :func:`run_case`."""
    def ns(p):
        return elements[p] if isinstance(elements, dict) else elements

    if warmup:
        best_of(case, degrees[0], ns(degrees[0])[0], **kw)
    return [best_of(case, p, n, repeats, **kw) for p in degrees for n in ns(p)]


def fit_rate(x, error, window=(1e-11, 1e-2), last=None):
    """Least-squares slope r of log(error) = c − r log(x) over the points with error in ``window`` (above
    the round-off or reference floor, below the pre-asymptotic range), or only the ``last`` of them
    (largest x).  Returns (r, number of points); r is NaN with fewer than 2 points.  With x = elements, r
    is the h-rate (error ~ h^r); with x = DOFs the rate per DOF."""
    x, e = np.asarray(x, float), np.asarray(error, float)
    order = np.argsort(x)
    x, e = x[order], e[order]
    keep = np.flatnonzero(np.isfinite(e) & (e >= window[0]) & (e <= window[1]))
    if last is not None:
        keep = keep[-last:]
    if len(keep) < 2:
        return np.nan, int(len(keep))
    slope = np.polyfit(np.log(x[keep]), np.log(e[keep]), 1)[0]
    return float(-slope), int(len(keep))


def fit_rates(samples, window=(1e-11, 1e-2), x="n_elements", last=None):
    """{degree: (rate, points)} of :func:`fit_rate` per degree (x: "n_elements" or "dofs")."""
    out = {}
    for p in sorted({s.degree for s in samples}):
        ss = [s for s in samples if s.degree == p]
        out[p] = fit_rate([getattr(s, x) for s in ss], [s.error for s in ss], window, last)
    return out


def cheapest(samples, tolerances=TOLERANCES):
    """{tolerance: the fastest sample (by t_total) with error ≤ tolerance, or None}."""
    out = {}
    for tol in tolerances:
        ok = [s for s in samples if np.isfinite(s.error) and s.error <= tol]
        out[tol] = min(ok, key=lambda s: s.t_total) if ok else None
    return out


def knobs(case, degree, n_elements, rtols=(1e-4, 1e-6, 1e-8, 1e-10, 1e-12), steps=(1, 2, 4, 8, 16, 32),
          gauss=None, reference=None, repeats=1):
    """One solver setting at a time, the others at their defaults, at a fixed (p, n): Newton ``rtol``
    (plus the reference code's "paper" criterion), the number of load steps, Gauss points per span
    (default p − 1 … p + 2) and the clamp (two fixed control points vs free stretch).  Returns samples
    labelled by ``knob`` ("rtol", "paper", "steps", "gauss", "clamp")."""
    gauss = gauss or tuple(range(max(1, degree - 1), degree + 3))
    settings = ([("rtol", dict(options=NewtonOptions(rtol=r))) for r in rtols]
                + [("paper", dict(options=NewtonOptions(criterion="paper")))]
                + [("steps", dict(n_steps=k)) for k in steps]
                + [("gauss", dict(n_gauss=g)) for g in gauss]
                + [("clamp", dict(free_stretch=False))])
    best_of(case, degree, n_elements, reference=reference)  # warm-up
    return [best_of(case, degree, n_elements, repeats, reference=reference, knob=knob, **kw)
            for knob, kw in settings]
