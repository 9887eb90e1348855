"""Nonlinear solvers: Newton with load stepping and cut-back, and arc-length continuation.

Load factor λ scales every load and every prescribed value of the scene.  Displacement control is a scene
whose driving DOF is prescribed (the load that goes with it is the reaction there); arc-length
continuation (Crisfield's cylindrical constraint) follows load-controlled scenes through limit points.
"""
import time
from dataclasses import dataclass, field

import numpy as np


class ConvergenceError(RuntimeError):
    """A load step did not converge after every allowed cut-back.  ``report`` holds the details; every step
    converged before it was already handed to the callback (and so written)."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


@dataclass
class NewtonOptions:
    """Convergence and step control.

    ``criterion="tight"`` (default, for verification): ‖R_free‖₂ ≤ rtol · max(‖f_int‖₂, ‖loads‖₂), or
    below the round-off floor 1e3 · ε · ‖Σ|f_e|‖₂ of the assembled element forces, or a last update
    max|du| ≤ utol · (model size) once the residual has stalled at round-off.
    ``criterion="paper"``: the reference code's ratios (formulation.md §8): max|R_free| / ‖f_int‖₂ < 5e-3
    and max|du| / max|U − U_prev| < 1e-2 on translations, checked from the 2nd iteration on.
    """

    rtol: float = 1e-10
    utol: float = 1e-12  # negligible update, relative to the model size (and in radians for twists)
    criterion: str = "tight"
    max_iter: int = 30
    max_cuts: int = 8
    growth: float = 2.0
    predictor: bool = True  # secant extrapolation from the last two converged steps (if it lowers the energy)
    divergence: float = 1e8  # residual growth over the first iteration's that counts as divergence
    line_search: bool = False  # backtrack (halving, ≤ 6 times) while the update raises the total energy

    def __post_init__(self):
        if self.criterion not in ("tight", "paper"):
            raise ValueError(f"unknown convergence criterion {self.criterion!r}; use 'tight' or 'paper'")
        if not (0 < self.rtol < 1):
            raise ValueError(f"rtol must lie in (0, 1), got {self.rtol}")
        if self.max_iter < 1 or self.max_cuts < 0 or not self.growth >= 1 or not self.utol >= 0:
            raise ValueError(f"NewtonOptions: need max_iter >= 1, max_cuts >= 0, growth >= 1 and utol >= 0, got "
                             f"{self.max_iter}, {self.max_cuts}, {self.growth}, {self.utol}")


@dataclass
class StepResult:
    """One converged step: load factor, nodal state (n_nodes, 4), iterations, residual history, energies
    (by role and term, see Problem.energy_by_role), external potential, internal force vector, wall time."""

    step: int
    lam: float
    U: np.ndarray
    iterations: int
    residuals: list
    energy: np.ndarray
    external: float
    f_int: np.ndarray
    seconds: float
    timings: dict = field(default_factory=dict)


def _converged(problem, out, du, U, U_prev, lam, it, opt):
    r = out["residual"][problem.free]
    if opt.criterion == "tight":
        scale = max(np.linalg.norm(out["f_int"]), out["load_norm"])
        floor = 1e3 * np.finfo(float).eps * np.linalg.norm(out["f_abs"])
        if np.linalg.norm(r) <= max(opt.rtol * scale, floor):
            return True
        # at the round-off floor the residual stalls while the updates vanish: stop on a negligible update
        return it >= 1 and np.abs(du).max() <= opt.utol * problem.length_scale
    if it < 1:
        return False
    tr = [i for i, c in enumerate(problem.comps) if c < 3]
    fi = out["f_int"].reshape(problem.n_nodes, problem.bs)[:, tr]
    ri = out["residual"].copy()
    ri[problem.fixed] = 0.0
    ri = ri.reshape(problem.n_nodes, problem.bs)[:, tr]
    dU = np.abs(problem.dofs(U) - problem.dofs(U_prev)).reshape(problem.n_nodes, problem.bs)[:, tr].max()
    dd = np.abs(du.reshape(problem.n_nodes, problem.bs)[:, tr]).max()
    return np.abs(ri).max() / max(np.linalg.norm(fi), 1e-300) < 5e-3 and dd / max(dU, 1e-300) < 1e-2


def newton(problem, U0, lam, opt, U_prev=None, history=None):
    """Newton iterations at fixed λ from ``U0`` (prescribed values imposed first).

    Returns (U, out, iterations, residual norms, timings) or raises FloatingPointError on divergence.
    The residual norms are appended to ``history`` (a list, if given) as they are computed, so that they
    are known when the iterations fail.
    """
    U = problem.impose(U0, lam)
    U_prev = U0 if U_prev is None else U_prev
    hist = [] if history is None else history
    t = dict(kernel_assembly=0.0, solve=0.0)
    du = np.zeros(problem.n_dofs)
    for it in range(opt.max_iter + 1):
        t0 = time.perf_counter()
        out = problem.evaluate(U, lam, order=2)
        t["kernel_assembly"] += time.perf_counter() - t0
        rn = np.linalg.norm(out["residual"][problem.free])
        if not np.isfinite(rn):
            raise FloatingPointError("residual is NaN/inf")
        hist.append(rn)
        if _converged(problem, out, du, U, U_prev, lam, it, opt):
            return U, out, it, hist, t
        if it == opt.max_iter:
            break
        if it >= 2 and rn > opt.divergence * max(hist[0], 1e-300):
            raise FloatingPointError(f"residual grew from {hist[0]:.3e} to {rn:.3e}")
        t0 = time.perf_counter()
        du = problem.solve_linear(-out["residual"])
        t["solve"] += time.perf_counter() - t0
        U = _line_search(problem, U, du, lam, out) if opt.line_search else problem.nodal(problem.dofs(U) + du, U)
    raise FloatingPointError(f"no convergence in {opt.max_iter} iterations (residuals {hist[-3:]})")


def _safeguarded(problem, secant, U_start, lam):
    """The secant prediction, unless its total potential energy at λ exceeds that of the last converged
    state (both with the prescribed values at λ): a secant of displacements stretches parts that rotate
    (a roll-up under an end moment), and Newton then needs more iterations than from the last state."""
    def energy(U):
        try:
            o = problem.evaluate(problem.impose(U, lam), lam, order=0)
        except FloatingPointError:
            return np.inf
        return o["energy"].sum() + o["external"]
    return secant if energy(secant) <= energy(U_start) else U_start


def _line_search(problem, U, du, lam, out):
    """U + α du with the largest α ∈ {1, ½, …, 1/64} that does not raise the total potential energy."""
    u = problem.dofs(U)
    e0 = out["energy"].sum() + out["external"]
    tol = 1e-12 * (abs(e0) + abs(out["residual"] @ du))
    alpha = 1.0
    for _ in range(6):
        trial = problem.nodal(u + alpha * du, U)
        try:
            o = problem.evaluate(trial, lam, order=0)
            if o["energy"].sum() + o["external"] <= e0 + tol:
                return trial
        except FloatingPointError:
            pass
        alpha /= 2
    return problem.nodal(u + du, U)


def solve(problem, n_steps=10, lam_end=1.0, options=None, callback=None, U0=None, lam0=0.0, history=None):
    """Load-stepping Newton from λ = ``lam0`` to ``lam_end`` in nominally ``n_steps`` equal steps.

    A failed step (no convergence, NaN, divergence, singular tangent) is retried with half the increment, at
    most ``options.max_cuts`` times in a row; after a success the increment grows by ``options.growth`` up to
    the nominal one; the last step lands exactly on ``lam_end``.  ``callback(result)`` is called with each
    converged :class:`StepResult` before the next step starts (write results there).  When a step fails
    for good, :class:`ConvergenceError` reports the last converged step and λ, the residual norms of the
    last attempt (``residuals``) and of every attempt (``attempts``), and a ``suggestion``.

    ``history`` (restart): the StepResults of an earlier run to continue (from its step 0).  The run goes on
    from the last (its U and λ replace ``U0``), numbers its steps on from there and takes the secant
    predictor from the last two; ``n_steps`` and ``lam_end`` are those of the whole run (λ starts at the
    history's first step), so the increments, and with them the answers, are the uninterrupted run's
    (unless a cut-back was still being regrown when the history ended).

    Returns the list of StepResults (including the initial state as step 0, or the history).
    """
    opt = options or NewtonOptions()
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    problem.check_supported()
    prev = None
    if history:
        results = list(history)
        lam0, prev = results[0].lam, (results[-2] if len(results) > 1 else None)
    else:
        U = np.zeros((problem.n_nodes, 4)) if U0 is None else np.array(U0, dtype=float)
        out = problem.evaluate(problem.impose(U, lam0), lam0, order=1)
        results = [StepResult(0, lam0, problem.impose(U, lam0), 0, [], out["energy"], out["external"],
                              out["f_int"], 0.0)]
        if callback:
            callback(results[0])
    dl_max = (lam_end - lam0) / n_steps
    dl, lam, cuts, attempts = dl_max, results[-1].lam, 0, []
    while (lam_end - lam) * np.sign(dl_max) > 1e-14 * abs(lam_end - lam0):
        step = dl if abs(lam_end - lam) > abs(dl) * (1 + 1e-12) else lam_end - lam
        t0 = time.perf_counter()
        U_start = results[-1].U
        guess = U_start
        if opt.predictor and prev is not None:
            guess = _safeguarded(problem, U_start + (step / (results[-1].lam - prev.lam)) * (U_start - prev.U),
                                 U_start, lam + step)
        attempt = []
        try:
            Un, out, its, hist, tim = newton(problem, guess, lam + step, opt, U_start, history=attempt)
        except FloatingPointError as err:
            cuts += 1
            attempts.append(dict(attempted_lambda=lam + step, error=str(err), residuals=attempt))
            if cuts > opt.max_cuts:
                report = dict(last_converged_lambda=lam, last_converged_step=results[-1].step,
                              attempted_lambda=lam + step, error=str(err), cut_backs=cuts - 1,
                              residuals=attempt, attempts=attempts,
                              suggestion="use more load steps, displacement or arc-length control, "
                                         "or check supports (a free rigid-body mode makes the tangent singular)")
                raise ConvergenceError(f"step to lambda={lam + step:.6g} failed after {cuts - 1} cut-backs: "
                                       f"{err}", report) from err
            dl = step / 2
            continue
        lam += step
        cuts, attempts = 0, []
        prev = results[-1]
        res = StepResult(len(results), lam, Un, its, hist, out["energy"], out["external"], out["f_int"],
                         time.perf_counter() - t0, tim)
        results.append(res)
        if callback:
            callback(res)
        dl = np.sign(dl_max) * min(abs(step) * opt.growth, abs(dl_max))
    return results


def arc_length(problem, ds, n_steps, options=None, callback=None, lam_max=np.inf, U0=None, stop=None):
    """Crisfield's cylindrical arc-length method for load-controlled scenes (no non-zero prescribed values).

    Each step moves a distance ``ds`` in DOF space (‖Δu‖ = ds); the load factor follows, through limit
    points.  The increment is halved on failure (up to ``options.max_cuts`` times) and regrown after success.
    ``stop(result)`` returning True ends the trace early.  Returns the list of StepResults.
    """
    opt = options or NewtonOptions()
    if not (np.isfinite(ds) and ds > 0) or n_steps < 1:
        raise ValueError(f"arc-length control needs ds > 0 and n_steps >= 1, got ds={ds}, n_steps={n_steps}")
    if np.any(problem.fixed_values != 0):
        raise ValueError("arc-length control needs a load-controlled scene (all prescribed values zero)")
    if not np.any(problem.f_ext) and not problem.scene.moments:
        raise ValueError("arc-length control needs a load (the scene has none)")
    if problem.scene.moments:
        raise ValueError("arc-length control supports nodal loads only")
    problem.check_supported()
    U = np.zeros((problem.n_nodes, 4)) if U0 is None else np.array(U0, dtype=float)
    out = problem.evaluate(U, 0.0, order=1)
    results = [StepResult(0, 0.0, U, 0, [], out["energy"], out["external"], out["f_int"], 0.0)]
    if callback:
        callback(results[0])
    q = problem.f_ext.copy()
    q[problem.fixed] = 0.0
    dir_prev, lam, dsk, cuts = None, 0.0, ds, 0
    while len(results) <= n_steps and lam < lam_max:
        t0 = time.perf_counter()
        u0 = problem.dofs(results[-1].U)
        hist = []
        try:
            out = problem.evaluate(results[-1].U, lam, order=2)
            ut = problem.solve_linear(q)
            sgn = 1.0 if dir_prev is None else np.sign(ut @ dir_prev) or 1.0
            dlam = sgn * dsk / np.linalg.norm(ut)
            du = dlam * ut
            lam_k = lam + dlam
            u = u0 + du
            corr = du
            for it in range(opt.max_iter + 1):
                Uk = problem.nodal(u, results[-1].U)
                out = problem.evaluate(Uk, lam_k, order=2)
                rn = np.linalg.norm(out["residual"][problem.free])
                if not np.isfinite(rn):
                    raise FloatingPointError("residual is NaN/inf")
                hist.append(rn)
                if it > 0 and _converged(problem, out, corr, Uk, results[-1].U, lam_k, it, opt):
                    break
                if it == opt.max_iter:
                    raise FloatingPointError("no convergence")
                dur = problem.solve_linear(-out["residual"])
                dut = problem.solve_linear(q)
                # ‖Δu + dur + δλ dut‖² = ds²  →  a δλ² + b δλ + c = 0
                a_, b_, c_ = dut @ dut, 2 * dut @ (du + dur), (du + dur) @ (du + dur) - dsk**2
                disc = b_ * b_ - 4 * a_ * c_
                if disc < 0:
                    raise FloatingPointError("arc-length constraint has no real root")
                roots = ((-b_ + np.sqrt(disc)) / (2 * a_), (-b_ - np.sqrt(disc)) / (2 * a_))
                cand = [du + dur + r * dut for r in roots]
                k = int(np.argmax([c @ du for c in cand]))  # the root that keeps going forward
                corr = cand[k] - du
                du, lam_k = cand[k], lam_k + roots[k]
                u = u0 + du
        except FloatingPointError as err:
            cuts += 1
            if cuts > opt.max_cuts:
                raise ConvergenceError(f"arc-length step failed after {cuts - 1} cut-backs: {err}",
                                       dict(last_converged_lambda=lam, last_converged_step=results[-1].step,
                                            error=str(err), residuals=hist,
                                            suggestion="use a smaller arc length ds")) from err
            dsk /= 2
            continue
        cuts = 0
        dir_prev = du
        lam = lam_k
        res = StepResult(len(results), lam, Uk, it, hist, out["energy"], out["external"], out["f_int"],
                         time.perf_counter() - t0)
        results.append(res)
        if callback:
            callback(res)
        if stop is not None and stop(res):
            break
        dsk = min(dsk * opt.growth, ds)
    return results
