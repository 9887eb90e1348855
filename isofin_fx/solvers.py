"""Nonlinear solvers: Newton with load stepping and cut-back, and arc-length continuation.

Load factor λ scales every load and every prescribed value of the scene.  Displacement control is a scene
whose driving DOF is prescribed (the load that goes with it is the reaction there); arc-length
continuation (Crisfield's cylindrical constraint) follows load-controlled scenes through limit points.
"""
import math
import numbers
import time
from dataclasses import dataclass, field, replace

import numpy as np


class ConvergenceError(RuntimeError):
    """A load step did not converge after every allowed cut-back.  ``report`` holds the details; every step
    converged before it was already handed to the callback (and so written)."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


@dataclass
class NewtonOptions:
    """Convergence and step control of :func:`newton`, :func:`solve` and :func:`arc_length`.

    Convergence criteria (``criterion``):

    * ``"tight"`` (default, for verification): ‖R_free‖₂ ≤ rtol · max(‖f_int‖₂, ‖loads‖₂), or below the
      round-off floor 1e3 · ε · ‖Σ|f_e|‖₂ of the assembled element forces, or a last update
      max|du| ≤ utol · (model size) once the residual has stalled at round-off.
    * ``"paper"``: the reference code's ratios (formulation.md §8): max|R_free| / ‖f_int‖₂ < 5e-3 and
      max|du| / max|U − U_prev| < 1e-2 on translations, checked from the 2nd iteration on.
    * ``"energy"`` (for networks, :meth:`for_networks`): junction arcs and strips are ~1e10 times stiffer
      than the fibres' bending, so rounding the coordinates (ε|x|) puts a noise floor on R far above any
      fixed relative tolerance, and noise-driven updates defeat update-size tests.  The noise is
      self-equilibrated per element (it moves neither the solution nor the face reactions), so the step
      ends when (a) |du_k·R_k| ≤ ``etol`` · |du_0·R_0| (Bathe's energy criterion: round-off in stiff
      directions contributes R²/K and drops out; du_k is applied), or (b) ‖R_free‖ ≤ rtol · ‖f_int‖, or
      (c) ‖R_free‖ ≤ ``noise_factor`` × the residual noise (the change of R under a random 1-ulp
      perturbation of the coordinates, measured once per step) on ``noise_hits`` consecutive iterations
      after the first correction (iterating on only feeds noise into near-singular modes).

    Fallback (any criterion; ``fallback=None`` disables it): when ``max_iter`` iterations pass, or the
    smallest residual has not halved for ``stall`` iterations (for ``fallback_stall`` iterations once an
    iterate is acceptable), the iterate with the smallest max|R_free| / ‖f_int‖₂ is accepted if that ratio
    is ≤ ``fallback`` (the reference code's 5e-3) and the step is marked "fallback" in
    ``StepResult.timings["criterion"]`` instead of being cut back.  Such steps happen at instabilities of
    networks (a fibre snapping through, a loop forming at a gripped end); there Newton often settles into a
    2-cycle between a good iterate and one that strains a stiff junction along a near-mechanism, which no
    further iteration leaves (``for_networks``: ``fallback_stall=10``).

    ``damping``: Levenberg–Marquardt safeguard — an update raising the total energy (beyond 1e-11 of it) is
    recomputed with μ|diag| added to the tangent's diagonal (positive definite for a large enough μ even
    where the tangent is indefinite, as past a fold), μ = 1e-4, ×10 per rejection, ÷10 per accepted update
    down to 0.  Fixed points are Newton's (R = 0), only the path changes.
    ``line_search``: backtrack (halving, ≤ 6 times) while the update raises the total energy; ``"retry"``:
    only in a second attempt at a step that failed without it (with the exact tangent), before cutting back.
    ``tangent``: ``"exact"`` (the energy's Hessian) or ``"mip"`` (mixed integration point: the geometric
    stiffness from the stresses linearised at the previous iterate, carried over to the next step's
    predictor; ``Problem.evaluate``), same residual and solutions, far fewer iterations for slender beams.

    ``rebase``: after each converged step (:func:`solve`, :func:`arc_length`), when a tangent has turned past
    this cosine from its frame's, all frames are rebased onto the current directors
    (:meth:`Problem.update_frames`).  The default 1 rebases after every step: Bauer's frame is singular
    at t = −T (a fibre folding back) and objective only to first order (a rigid rotation by φ with the
    twists relaxed stores spurious energy ∝ φ⁶ in curved junction arcs); rebased every step, the frame
    follows the deformation and both go (a rotation in n steps stores n² times one step's, ∝ n⁻⁴).  The
    price: answers depend on the load path at the level of the discretisation error.  ``None`` keeps the
    reference frames (path independent).

    Step control (:func:`solve`): secant predictor (with the exact tangent only if it does not raise the
    total energy: a secant of rotating parts stretches them), retries of a failed step as ``tangent`` and
    ``line_search`` ask for (after a hard step, one of more than 10 iterations that only the line-search retry
    converged, the next step starts with that retry: such steps come in runs), halving cut-back on failure (at most
    ``max_cuts`` in a row), growth by ``growth`` after success up to the nominal increment; the run stops
    (ConvergenceError) after ``crawl`` consecutive steps shorter than 1e-2 of the nominal one.
    ``jump``: when a step of at most 2^(1 − ``jump_cuts``) nominal increments has failed (the ``jump_cuts``-th
    failure after a nominal step; sooner where the steps have already shrunk towards a fold; default: after
    every cut-back), or ``jump_after`` consecutive steps have crawled (each shorter than 1e-2 of the nominal
    one), the next step is tried from the last converged state (no predictor) with these increments (× the
    nominal one, in turn); if all fail, the cut-backs (skipping increments a jump tried) or the crawl go on
    where they were (a step that fails after every cut-back stops the run; the jumps are tried once per
    converged state).  Under displacement
    control a part of a network can snap through: the load path has a fold just ahead, no step short of it
    converges, but one beyond it lands on the branch the structure snaps to (the quasi-static response
    jumps, as in experiments).  Such steps are marked " (jump)" in ``timings["criterion"]``.
    ``jump_damped``: the last try of each jump (after those of :func:`_step`) is Newton with the exact tangent
    and ``damping``, for at most this many iterations, without stall limit: from the pre-snap state it
    follows the energy down through the snap to the branch beyond, where Newton from that state misses it
    (marked " (damped retry)").  It is not ended by the fallback acceptance (the energy falls while the
    residual does not; an iterate in mid-snap is no equilibrium), but when all its iterations have passed,
    its best iterate, if within ``fallback``, is held as the last resort: only when the step would otherwise
    stop the run (every jump and cut-back failed) is the best of those held since the last converged step
    taken, marked "fallback (damped retry) (jump)".  (At folds of large networks the damped tries can cycle
    for all their iterations through iterates as close to equilibrium as the fallback steps around them.)
    """

    rtol: float = 1e-10
    utol: float = 1e-12  # negligible update, relative to the model size (and in radians for twists)
    criterion: str = "tight"
    etol: float = 1e-12
    noise_factor: float = 10.0
    noise_hits: int = 1
    fallback: float = None
    stall: int = 30
    fallback_stall: int = None
    max_iter: int = 30
    max_cuts: int = 8
    growth: float = 2.0
    crawl: int = 25
    jump_after: int = 25
    jump_cuts: int = None
    jump_damped: int = None
    predictor: bool = True  # secant extrapolation from the last two converged steps
    divergence: float = 1e8  # residual growth over the first iteration's that counts as divergence
    line_search: object = False  # False, True or "retry"
    damping: bool = False
    tangent: str = "exact"
    rebase: float = 1.0
    jump: tuple = ()

    def __post_init__(self):
        if self.criterion not in ("tight", "paper", "energy"):
            raise ValueError(f"unknown convergence criterion {self.criterion!r}; use 'tight', 'paper' or 'energy'")
        for name in ("rtol", "etol"):
            v = getattr(self, name)
            if not (0 < v < 1):
                raise ValueError(f"{name} must lie in (0, 1), got {v}")
        for name in ("max_iter", "max_cuts", "stall", "crawl", "jump_after", "noise_hits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < (0 if name == "max_cuts" else 1):
                raise ValueError(f"{name} must be an integer >= {0 if name == 'max_cuts' else 1}, got {v!r}")
        if not self.growth >= 1:
            raise ValueError(f"growth must be >= 1, got {self.growth}")
        if self.line_search not in (False, True, "retry"):
            raise ValueError(f"line_search must be False, True or 'retry', got {self.line_search!r}")
        if self.tangent not in ("exact", "mip"):
            raise ValueError(f"unknown tangent {self.tangent!r}; use 'exact' or 'mip'")
        if self.rebase is not None and not (-1 < self.rebase <= 1):
            raise ValueError(f"rebase must be None or a cosine in (-1, 1], got {self.rebase}")
        if not isinstance(self.jump, (tuple, list)) or not all(
                isinstance(f, numbers.Real) and not isinstance(f, bool) and 0 < f <= 10 for f in self.jump):
            raise ValueError(f"jump must be a tuple of increments in (0, 10] (× the nominal one), got {self.jump!r}")
        for name in ("fallback_stall", "jump_cuts", "jump_damped"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1):
                raise ValueError(f"{name} must be None or an integer >= 1, got {v!r}")
        if self.fallback is not None and not (0 < self.fallback < 1):
            raise ValueError(f"fallback must be None or lie in (0, 1), got {self.fallback}")

    @classmethod
    def for_networks(cls, **kw):
        """Production settings for fibre networks: energy criterion, fallback at the reference code's
        5e-3 residual ratio, 10 cut-backs, mixed-integration-point tangent, a line-search retry of failed
        steps, jumps of ¼, ½, 1 and 2 nominal increments past a snap-through (after 4 cut-backs or 5 crawling
        steps: each failed attempt at a large network costs minutes), each jump's last try damped Newton of up
        to 200 iterations, a try that cycles with an acceptable iterate at hand ends after 10 iterations without
        gain.  Verification:
        ``for_networks(etol=1e-14, noise_hits=2, fallback=None)``."""
        return cls(**{**dict(criterion="energy", fallback=5e-3, max_cuts=10, tangent="mip", line_search="retry",
                             jump=(0.25, 0.5, 1.0, 2.0), jump_after=5, jump_cuts=4, jump_damped=200,
                             fallback_stall=10), **kw})


@dataclass
class StepResult:
    """One converged step: load factor, nodal state (n_nodes, 4), iterations, residual history, energies
    (by role and term, see Problem.energy_by_role), external potential, internal force vector, wall time,
    and ``timings`` (seconds in kernel_assembly, solve, noise; ``criterion``: the test that ended the step;
    ``tangent_reversal``: Problem.tangent_reversal before the frames were rebased; ``rebased``: Gauss points
    rebased after the step; ``retry``: the index of the try of ``solvers._step`` that converged it;
    ``failed_tries``, ``failed_iterations``, ``failed_seconds``: the Newton tries that failed on the way to
    this step — in failed attempts at other increments and before the try that converged it —, their
    iterations and wall time; ``seconds`` is the wall time of the attempt that converged, its failed tries
    included)."""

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


def _fallback_ratio(rfree, f_int):
    """The fallback's measure of an iterate: max|R_free| / ‖f_int‖₂ (the reference code's residual ratio)."""
    return float(np.abs(rfree).max(initial=0.0)) / max(np.linalg.norm(f_int), 1e-300)


def _noise(problem, U, lam, out):
    """‖ΔR_free‖ under a random 1-ulp relative perturbation of the current coordinates (translations)."""
    X = problem.scene.model.X
    rng = np.random.default_rng(0)
    Up = U.copy()
    Up[:, :3] += (np.abs(X) + np.abs(U[:, :3])) * np.finfo(float).eps * rng.uniform(-1, 1, X.shape)
    r = problem.evaluate(Up, lam, order=1)["residual"]
    return float(np.linalg.norm((r - out["residual"])[problem.free]))


def _update(problem, U, lam, out, opt, t, state):
    """Newton update from the tangent held by ``problem`` (that of U, BCs not applied yet), with the
    Levenberg–Marquardt energy safeguard if ``opt.damping``."""
    while True:
        if state["mu"] > 0:
            problem.damp(state["mu"])
        t0 = time.perf_counter()
        du = problem.solve_linear(-out["residual"])
        t["solve"] += time.perf_counter() - t0
        if not opt.damping:
            return du
        E0 = float(out["energy"].sum() + out["external"])
        t0 = time.perf_counter()
        try:
            o = problem.evaluate(problem.nodal(problem.dofs(U) + du, U), lam, order=0)
            E1 = float(o["energy"].sum() + o["external"])
        except FloatingPointError:
            E1 = math.inf
        t["kernel_assembly"] += time.perf_counter() - t0
        if E1 <= E0 + 1e-11 * abs(E0):
            state["mu"] = state["mu"] / 10 if state["mu"] > 1e-8 else 0.0
            return du
        state["mu"] = 1e-4 if state["mu"] == 0 else 10 * state["mu"]
        if state["mu"] > 1e6:
            raise FloatingPointError("no energy-decreasing update (damping μ > 1e6)")


def _tries(opt, jump=False):
    """The tries of :func:`_step`: [(options, label)]; for a ``jump`` the damped one last (``opt.jump_damped``)."""
    exact = replace(opt, tangent="exact", line_search=opt.line_search is True)
    tries = [(opt, "")] + ([(exact, " (exact retry)")] if opt.tangent == "mip" else [])
    if opt.line_search == "retry":
        tries.append((replace(exact, line_search=True), " (line-search retry)"))
    if jump and opt.jump_damped:
        tries.append((replace(exact, line_search=False, damping=True, max_iter=opt.jump_damped,
                              stall=opt.jump_damped, fallback_stall=None), " (damped retry)"))
    return tries


def _first_try(opt, iterations, retry):
    """The try of :func:`_step` to start the next step with: after a hard step (more than 10 Newton
    iterations) that only the line-search retry converged, that retry (such steps come in runs: a part of
    the structure snapping through), else the first."""
    return retry if iterations > 10 and opt.line_search == "retry" and retry == len(_tries(opt)) - 1 else 0


_MIP_DIVERGENCE = 10.0  # residual growth that ends a mixed-integration-point attempt (solve retries exactly)


def newton(problem, U0, lam, opt, U_prev=None, history=None):
    """Newton iterations at fixed λ from ``U0`` (prescribed values imposed first), criteria of
    :class:`NewtonOptions`.

    Returns (U, out, iterations, residual norms, timings) — ``timings["criterion"]`` names the test that
    ended the iterations — or raises FloatingPointError (divergence, NaN, no convergence).  The residual
    norms are appended to ``history`` (a list, if given) as they are computed, so that they are known when
    the iterations fail; the last is that of the state returned (for a fallback acceptance the accepted
    iterate's, appended again after the try's last: the CSV's ``residual`` is the step's last norm).
    """
    U = problem.impose(U0, lam)
    U_prev = U0 if U_prev is None else U_prev
    hist = [] if history is None else history
    t = dict(kernel_assembly=0.0, solve=0.0, noise=0.0)
    du = np.zeros(problem.n_dofs)
    energy = opt.criterion == "energy"
    mip = opt.tangent == "mip"
    e0, noise, low, last_gain = None, None, 0, 0
    best = (np.inf, None, None)
    state = dict(mu=0.0)
    # when imposing the prescribed values moved the start (a jump at the grips: the first step of a run),
    # the first update's energy is the jump's, not the step's: the energy criterion is relative to the
    # second update's then
    jump = float(np.abs(problem.dofs(U) - problem.dofs(np.asarray(U0, dtype=float))).max(initial=0.0))
    first_e = 1 if jump > 1e-12 * problem.length_scale else 0

    def done(U, out, it, how):
        t["criterion"] = how
        return U, out, it, hist, t

    for it in range(opt.max_iter + 1):
        t0 = time.perf_counter()
        out = problem.evaluate(U, lam, order=2, mip=mip)
        t["kernel_assembly"] += time.perf_counter() - t0
        rfree = out["residual"][problem.free]
        rn = float(np.linalg.norm(rfree))
        if not np.isfinite(rn):
            raise FloatingPointError("residual is NaN/inf")
        hist.append(rn)
        ratio = _fallback_ratio(rfree, out["f_int"])
        if ratio < 0.5 * best[0]:
            last_gain = it
        if ratio < best[0]:
            best = (ratio, U, out)
        if energy:
            if noise is None:
                t0 = time.perf_counter()
                noise = _noise(problem, U, lam, out)
                t["noise"] += time.perf_counter() - t0
            if rn <= opt.rtol * max(np.linalg.norm(out["f_int"]), out["load_norm"]):
                return done(U, out, it, "residual")
            low = low + 1 if (rn <= opt.noise_factor * noise and it >= 1) else 0
            if low >= opt.noise_hits:
                return done(U, out, it, "noise")
        elif _converged(problem, out, du, U, U_prev, lam, it, opt):
            return done(U, out, it, opt.criterion)
        if it == opt.max_iter or it - last_gain >= opt.stall or (
                opt.fallback_stall is not None and opt.fallback is not None
                and it - last_gain >= opt.fallback_stall and best[0] <= opt.fallback):
            break
        if it >= 2 and rn > (_MIP_DIVERGENCE if mip else opt.divergence) * max(hist[0], 1e-300):
            raise FloatingPointError(f"residual grew from {hist[0]:.3e} to {rn:.3e}")
        du = _update(problem, U, lam, out, opt, t, state)
        if opt.line_search is True:
            U = _line_search(problem, U, du, lam, out)
        else:
            U = problem.nodal(problem.dofs(U) + du, U)
        if energy:
            e = abs(float(du @ out["residual"]))
            e0 = e if (e0 is None and it >= first_e) else e0
            if e0 is not None and e <= opt.etol * e0 and it > first_e:
                t0 = time.perf_counter()
                out = problem.evaluate(U, lam, order=1, mip=mip)
                t["kernel_assembly"] += time.perf_counter() - t0
                hist.append(float(np.linalg.norm(out["residual"][problem.free])))
                return done(U, out, it + 1, "energy")
    if opt.fallback is not None and best[0] <= opt.fallback:
        its = len(hist) - 1
        hist.append(float(np.linalg.norm(best[2]["residual"][problem.free])))  # the accepted iterate's, last
        return done(best[1], best[2], its, "fallback")
    raise FloatingPointError(f"no convergence in {len(hist) - 1} iterations (residuals "
                             f"{['%.2e' % h for h in hist[-3:]]}"
                             + (f", noise {noise:.2e})" if noise is not None else ")"))


def _step(problem, guess, lam, opt, U_start, attempt, first=0, jump=False, failed=None, reserve=None):
    """Newton at λ from ``guess``, then the retries ``opt`` asks for: the exact tangent after a failure with
    the mixed-point one (its stresses can overshoot after a large first update), then the exact tangent with
    a line search (``line_search="retry"``), and for a ``jump`` damped Newton (``opt.jump_damped``).
    ``first`` > 0 (:func:`solve`: the try that converged the last hard step) goes first; if it ends only by the fallback acceptance, the others follow in their order and its
    fallback is taken only if they all fail.  The damped try counts as failed when it ends by the fallback;
    its result is then appended to ``reserve`` (a list, if given) as (fallback ratio, newton's tuple, index of
    the try, λ, index of its entry in ``failed``).  ``attempt`` collects the residual norms of the last try,
    ``failed`` (a list, if given) (iterations, seconds) of every try that failed.
    Returns (newton's tuple with its criterion labelled with the retry, index of the try) or raises the last
    FloatingPointError."""
    tries = _tries(opt, jump)
    first = min(first, len(tries) - 1)
    order = [first] + [k for k in range(len(tries)) if k != first]
    held = None  # the shortcut's fallback, the last resort
    for n, k in enumerate(order):
        if n or k:
            problem.reset_linearisation()
            attempt.clear()
        o, label = tries[k]
        t0, its = time.perf_counter(), None
        try:
            result = newton(problem, guess, lam, o, U_start, history=attempt)
            if jump and opt.jump_damped and k == len(tries) - 1 and result[4]["criterion"] == "fallback":
                ratio, its = _fallback_ratio(result[1]["residual"][problem.free], result[1]["f_int"]), result[2]
                if reserve is not None:
                    tim = {**result[4], "criterion": "fallback" + label}
                    reserve.append((ratio, (*result[:3], list(result[3]), tim), k, lam,
                                    len(failed) if failed is not None else None))
                raise FloatingPointError(f"no convergence in {its} iterations of the damped retry (its best "
                                         f"iterate, residual ratio {ratio:.2e}, held as the last resort)")
        except FloatingPointError:
            if failed is not None:
                failed.append((max(len(attempt) - 1, 0) if its is None else its, time.perf_counter() - t0))
            if n < len(order) - 1:
                continue
            if held is None:
                raise
            attempt[:] = held[0][3]
            return held
        result[4]["criterion"] += label
        if n == 0 and first and result[4]["criterion"].startswith("fallback"):
            held = ((*result[:3], list(result[3]), result[4]), k)
            continue
        return result, k


def _jumps(opt, dl_max, left):
    """The increment sizes |Δλ| of the jumps (``opt.jump`` × |dl_max|, at most ``left``), smallest first."""
    return sorted({min(f * abs(dl_max), abs(left)) for f in opt.jump})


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
    """Load-stepping Newton from λ = ``lam0`` to ``lam_end`` in nominally ``n_steps`` equal steps, starting
    from state ``U0`` (default the reference state).

    A failed step (no convergence, NaN, divergence, singular tangent) is retried with half the increment, at
    most ``options.max_cuts`` times in a row and not below 1e-9 of the nominal increment; after a success the
    increment grows by ``options.growth`` up to the nominal one; the last step lands exactly on ``lam_end``.
    ``callback(result)`` is called with each converged :class:`StepResult` before the next step starts (write
    results there).  When a step fails for good (after the jumps of ``options.jump``, if any, and no damped
    jump held an iterate within the fallback: the last resort of ``options.jump_damped``),
    :class:`ConvergenceError` reports the last converged step and λ, the residual norms of the last attempt
    (``residuals``) and of every attempt (``attempts``), the cut-backs and jumps, and a ``suggestion``.

    ``history`` (restart): the StepResults of an earlier run to continue (from its step 0).  The run goes on
    from the last (its U and λ replace ``U0``), numbers its steps on from there and takes the secant
    predictor from the last two; ``n_steps`` and ``lam_end`` are those of the whole run (λ starts at the
    history's first step) and the next increment is regrown from the history's last one, so the increments,
    and with them the answers, are the uninterrupted run's (unless the last step was a jump; with
    ``tangent="mip"`` the restart begins from a fresh linearisation, so the answers agree to the Newton
    tolerance).

    Returns the list of StepResults (including the initial state as step 0, or the history); raises
    ConvergenceError (every converged step already passed to ``callback``) when a step fails after every
    cut-back or the steps crawl (``options.crawl``).  A linearised problem runs :func:`linear_solve` instead (``n_steps`` and
    ``options`` unused).
    """
    if problem.linearised:
        if U0 is not None or lam0 != 0 or history:
            raise ValueError("a linearised run starts from the reference state (U0 = None, lam0 = 0)")
        return linear_solve(problem, lam_end, callback)
    opt = options or NewtonOptions()
    if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    problem.check_supported()
    prev = None
    if history:
        results = list(history)
        lam0, prev = results[0].lam, (results[-2] if len(results) > 1 else None)
        for r in results:  # the frames the run had rebased, in its order
            problem.update_frames(r.U, opt.rebase)
    else:
        U = problem.impose(np.zeros((problem.n_nodes, 4)) if U0 is None else np.array(U0, dtype=float), lam0)
        out = problem.evaluate(U, lam0, order=1)
        results = [StepResult(0, lam0, U, 0, [], out["energy"], out["external"], out["f_int"], 0.0)]
        problem.update_frames(U, opt.rebase)
        if callback:
            callback(results[0])
    span = lam_end - lam0
    dl_max = span / n_steps
    dl, lam, cuts, crawling, attempts, jumps, n_jumps = dl_max, results[-1].lam, 0, 0, [], None, 0
    failed = []  # (iterations, seconds) of the tries that failed since the last converged step
    reserve = []  # the damped tries' fallback iterates since then (_step), the last resort
    resume = tried = None  # the increment to go on with if no jump passes; the λ the jumps were tried from
    if len(results) > 1:  # a restart regrows the last increment as the uninterrupted run does
        dl = np.sign(span) * min(abs(results[-1].lam - results[-2].lam) * opt.growth, abs(dl_max))
    first = _first_try(opt, results[-1].iterations, results[-1].timings.get("retry", 0))
    while (lam_end - lam) * np.sign(span) > 1e-14 * abs(span):
        step = dl if abs(lam_end - lam) > abs(dl) * (1 + 1e-12) else lam_end - lam
        t0 = time.perf_counter()
        U_start = results[-1].U
        guess = U_start  # (a jump past an instability starts from the last converged state)
        if opt.predictor and prev is not None and jumps is None:
            guess = U_start + (step / (results[-1].lam - prev.lam)) * (U_start - prev.U)
            if opt.tangent == "exact":  # the mixed-point tangent continues best from the plain secant
                guess = _safeguarded(problem, guess, U_start, lam + step)
        attempt = []
        try:
            (Un, out, its, hist, tim), k = _step(problem, guess, lam + step, opt, U_start, attempt, first,
                                                 jumps is not None, failed, reserve)
        except FloatingPointError as err:
            problem.reset_linearisation()
            attempts.append(dict(attempted_lambda=lam + step, error=str(err), residuals=attempt))
            if jumps is None:
                cuts += 1
                cut = cuts <= opt.max_cuts and abs(step) / 2 > 1e-9 * abs(dl_max)  # (else λ no longer moves)
                small = (opt.jump_cuts is not None
                         and abs(step) <= abs(dl_max) * 2.0 ** (1 - opt.jump_cuts) * (1 + 1e-12))
                if cut and (not small or not opt.jump or tried == lam):
                    dl = step / 2
                    continue
                jumps = _jumps(opt, dl_max, lam_end - lam) if tried != lam else []
                n_jumps, tried, resume = (len(jumps) or n_jumps), lam, (step / 2 if cut else None)
            if jumps:
                dl = np.sign(span) * jumps.pop(0)
                continue
            if resume is not None:  # no jump passed: cut back or crawl on
                dl, jumps, resume = resume, None, None
                while any(abs(lam + dl - a["attempted_lambda"]) <= 1e-12 * abs(span) for a in attempts) \
                        and abs(dl) / 2 > 1e-9 * abs(dl_max):  # (a jump tried it)
                    dl, cuts = dl / 2, cuts + 1
                continue
            if not reserve:
                report = dict(last_converged_lambda=lam, last_converged_step=results[-1].step,
                              attempted_lambda=lam + step, error=str(err), cut_backs=max(cuts - 1, 0),
                              jumps=n_jumps, residuals=attempt, attempts=attempts,
                              suggestion="use more load steps, displacement or arc-length control, "
                                         "or check supports (a free rigid-body mode makes the tangent singular)")
                raise ConvergenceError(f"step to lambda={lam + step:.6g} failed after {max(cuts - 1, 0)} cut-backs"
                                       + (f" and {n_jumps} jumps" if n_jumps else "") + f": {err}",
                                       report) from err
            # the last resort: the damped jump whose best iterate came closest to equilibrium
            _, (Un, out, its, hist, tim), k, lam_r, entry = min(reserve, key=lambda r: r[0])
            step, jumps = lam_r - lam, []
            t0 = time.perf_counter() - failed.pop(entry)[1]  # (its try no longer counts as failed)
        lam += step
        tim.update(retry=k, failed_tries=len(failed), failed_iterations=sum(f[0] for f in failed),
                   failed_seconds=sum(f[1] for f in failed))
        cuts, attempts, n_jumps, failed, reserve = 0, [], 0, [], []
        if jumps is not None:
            tim["criterion"] += " (jump)"
        crawling = crawling + 1 if abs(step) < 1e-2 * abs(dl_max) else 0
        prev = results[-1] if jumps is None else None  # no secant across a jump
        jumps = resume = None
        first = _first_try(opt, its, k)
        tim["tangent_reversal"] = problem.tangent_reversal(Un)
        tim["rebased"] = problem.update_frames(Un, opt.rebase, tim["tangent_reversal"])
        res = StepResult(len(results), lam, Un, its, hist, out["energy"], out["external"], out["f_int"],
                         time.perf_counter() - t0, tim)
        results.append(res)
        if callback:
            callback(res)
        left = abs(lam_end - lam)
        dl = np.sign(span) * min(abs(step) * opt.growth, abs(dl_max))
        if crawling == opt.jump_after and opt.jump and left > 1e-14 * abs(span):  # crawling towards a fold
            jumps, resume, tried = _jumps(opt, dl_max, left), dl, lam
            n_jumps = len(jumps)
            dl = np.sign(span) * jumps.pop(0)
            continue
        if crawling >= opt.crawl:
            raise ConvergenceError(f"stuck at lambda={lam:.6g}: {crawling} consecutive steps below 1e-2 of the "
                                   "nominal increment", dict(last_converged_lambda=lam, crawl=crawling,
                                                             last_converged_step=res.step,
                                                             suggestion="the path may pass an instability: try "
                                                                        "arc-length control or damping"))
    return results


def arc_length(problem, ds, n_steps, options=None, callback=None, lam_max=np.inf, U0=None, stop=None,
               limit_tol=1e-8):
    """Crisfield's cylindrical arc-length method for load-controlled scenes (no non-zero prescribed values):
    nodal loads, end moments and 3-D (dead or follower) end moments, all scaled by λ.

    Each step moves a distance ``ds`` in DOF space (‖Δu‖ = ds); the load factor follows, through limit
    points.  The increment is halved on failure (up to ``options.max_cuts`` times) and regrown after success.
    The reference load q = −∂R/∂λ is re-evaluated at every iterate (moments depend on the state).
    ``stop(result)`` returning True ends the trace early.  Returns the list of StepResults.

    Limit points: after each converged step the tangent load increment dλ/ds = ±1/‖K⁻¹q‖ (its sign that of
    the step's direction) is evaluated at the new state; a change of sign against the step's own predictor
    means the step passed a limit point (a maximum or minimum of λ; bifurcations, where dλ/ds keeps its
    sign, are not detected).  It is refined by regula falsi (Illinois) on dλ/ds = 0 along the path, with
    arc-length steps back from the new state, until the quadratic estimate of λ at the limit differs from
    the refined state's λ by at most ``limit_tol`` · |λ| (at most 30 trial steps), and reported in the
    step's ``timings["limit_point"]``: a dict with ``lam`` (the estimate of λ at the limit), ``lam_state``
    (λ of the refined state), ``lam_error`` (their difference, the error estimate), ``U`` (the refined
    state), ``kind`` ("maximum" or "minimum"), ``trials``, ``converged`` and ``error`` (the message if a
    trial step failed, else None).  :func:`limit_points` lists them; :func:`limit_point_row` gives the CSV
    columns (``report.RunWriter(row=limit_point_row)``).
    """
    opt = options or NewtonOptions()
    if not (np.isfinite(ds) and ds > 0) or n_steps < 1:
        raise ValueError(f"arc-length control needs ds > 0 and n_steps >= 1, got ds={ds}, n_steps={n_steps}")
    if not (0 < limit_tol < 1):
        raise ValueError(f"limit_tol must lie in (0, 1), got {limit_tol}")
    if problem.linearised:
        raise ValueError(f"arc-length continuation needs a nonlinear effect set, not {problem.effects!r}")
    if np.any(problem.fixed_values != 0):
        raise ValueError("arc-length control needs a load-controlled scene (all prescribed values zero)")
    if not np.any(problem.f_ext) and not problem.scene.moments and not problem.couples:
        raise ValueError("arc-length control needs a load (the scene has none)")
    problem.check_supported()
    U = np.zeros((problem.n_nodes, 4)) if U0 is None else np.array(U0, dtype=float)
    out = problem.evaluate(U, 0.0, order=1)
    results = [StepResult(0, 0.0, U, 0, [], out["energy"], out["external"], out["f_int"], 0.0)]
    if callback:
        callback(results[0])
    ut = _load_tangent(problem, U, 0.0)
    dir_prev, lam, dsk, cuts = None, 0.0, ds, 0
    while len(results) <= n_steps and lam < lam_max:
        t0 = time.perf_counter()
        hist = []
        try:
            Uk, lam_k, du, it, out, sgn = _arc_step(problem, results[-1].U, lam, ut, dsk, dir_prev, opt, hist)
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
        problem.update_frames(Uk, opt.rebase)
        g_prev = sgn / np.linalg.norm(ut)  # dλ/ds at the step's start
        ut = _load_tangent(problem, Uk, lam)
        tim = {}
        if np.sign(ut @ du) != sgn:  # dλ/ds changed sign within the step: a limit point
            tim["limit_point"] = _refine_limit(problem, Uk, lam, du, ut, g_prev, opt, limit_tol)
        res = StepResult(len(results), lam, Uk, it, hist, out["energy"], out["external"], out["f_int"],
                         time.perf_counter() - t0, tim)
        results.append(res)
        if callback:
            callback(res)
        if stop is not None and stop(res):
            break
        dsk = min(dsk * opt.growth, ds)
    return results


def _load_tangent(problem, U, lam):
    """u_t = K⁻¹ q (n_dofs,) at the state (U, λ): the displacement per unit load factor along the path."""
    out = problem.evaluate(U, lam, order=2)
    q = out["loads"].copy()
    q[problem.fixed] = 0.0
    return problem.solve_linear(q)


def _arc_step(problem, U0, lam0, ut, ds, forward, opt, hist):
    """One cylindrical arc-length step of length ``ds`` from the converged state (U0, λ0) with load tangent
    ``ut`` there, its predictor ±ds ut/‖ut‖ pointing along ``forward`` (n_dofs,) (None: increasing λ).

    Returns (U, λ, Δu, iterations, evaluate output, predictor sign); residual norms are appended to ``hist``;
    raises FloatingPointError when Newton fails."""
    u0 = problem.dofs(U0)
    sgn = 1.0 if forward is None else (np.sign(ut @ forward) or 1.0)
    dlam = sgn * ds / np.linalg.norm(ut)
    du = dlam * ut
    lam_k = lam0 + dlam
    corr = du
    for it in range(opt.max_iter + 1):
        Uk = problem.nodal(u0 + du, U0)
        out = problem.evaluate(Uk, lam_k, order=2)
        rn = np.linalg.norm(out["residual"][problem.free])
        if not np.isfinite(rn):
            raise FloatingPointError("residual is NaN/inf")
        hist.append(rn)
        if it > 0 and _converged(problem, out, corr, Uk, U0, lam_k, it, opt):
            return Uk, lam_k, du, it, out, sgn
        if it == opt.max_iter:
            raise FloatingPointError("no convergence")
        q = out["loads"].copy()
        q[problem.fixed] = 0.0
        dur = problem.solve_linear(-out["residual"])
        dut = problem.solve_linear(q)
        # ‖Δu + dur + δλ dut‖² = ds²  →  a δλ² + b δλ + c = 0
        a_, b_, c_ = dut @ dut, 2 * dut @ (du + dur), (du + dur) @ (du + dur) - ds**2
        disc = b_ * b_ - 4 * a_ * c_
        if disc < 0:
            raise FloatingPointError("arc-length constraint has no real root")
        roots = ((-b_ + np.sqrt(disc)) / (2 * a_), (-b_ - np.sqrt(disc)) / (2 * a_))
        cand = [du + dur + r * dut for r in roots]
        k = int(np.argmax([c @ du for c in cand]))  # the root that keeps going forward
        corr = cand[k] - du
        du, lam_k = cand[k], lam_k + roots[k]


def _refine_limit(problem, Uk, lam_k, du_k, ut_k, g_prev, opt, tol, max_trials=30):
    """The limit point passed by the step of increment ``du_k`` (n_dofs,) that ended at (Uk, λk) (see
    :func:`arc_length`): regula falsi on g(σ) = dλ/ds (along du_k) at the state an arc-length step of length
    σ back from Uk reaches; g(0) from the load tangent ``ut_k`` at Uk, g(|du_k|) = ``g_prev`` the step's
    slope at its start.  Returns the report dict of :func:`arc_length`."""
    t0 = time.perf_counter()

    def slope(ut, d):  # dλ/ds along d
        return (np.sign(ut @ d) or 1.0) / np.linalg.norm(ut)

    sa, fa = 0.0, slope(ut_k, du_k)  # the bracket: σ and g at its ends
    sb, fb = float(np.linalg.norm(du_k)), g_prev
    kind = "maximum" if g_prev > 0 else "minimum"
    best, side, trials, message = None, 0, 0, None
    while trials < max_trials:
        sig = (sa * fb - sb * fa) / (fb - fa)
        trials += 1
        try:
            U, lam = _arc_step(problem, Uk, lam_k, ut_k, sig, -du_k, opt, [])[:2]
            g = slope(_load_tangent(problem, U, lam), du_k)
        except FloatingPointError as e:
            message = str(e)
            break
        gp = (fb - fa) / (sb - sa)  # dg/dσ across the bracket (> 0 at a maximum)
        # λ along the backward path: dλ/dσ = −g, so the stationary value is λ + g²/(2 g')
        cand = dict(lam=lam + g * g / (2.0 * gp), lam_state=lam, U=U)
        cand["lam_error"] = abs(cand["lam"] - lam)
        if best is None or cand["lam_error"] < best["lam_error"]:
            best = cand
        if best["lam_error"] <= tol * abs(lam):
            break
        if np.sign(g) == np.sign(fa):  # Illinois: halve the end kept twice in a row
            sa, fa = sig, g
            fb, side = (fb * 0.5 if side == 1 else fb), 1
        else:
            sb, fb = sig, g
            fa, side = (fa * 0.5 if side == -1 else fa), -1
    if best is None:
        best = dict(lam=lam_k, lam_state=lam_k, U=Uk, lam_error=float("inf"))
    return dict(lam=float(best["lam"]), lam_state=float(best["lam_state"]), lam_error=float(best["lam_error"]),
                U=best["U"], kind=kind, trials=trials, converged=bool(best["lam_error"] <= tol * abs(best["lam_state"])),
                error=message, seconds=time.perf_counter() - t0)


def limit_points(results):
    """The limit points an :func:`arc_length` run reported, in path order (list of dicts, see there)."""
    return [r.timings["limit_point"] for r in results if "limit_point" in r.timings]


def limit_point_row(problem, result):
    """CSV columns of a step for ``report.RunWriter(row=limit_point_row)``: ``limit_lam`` and
    ``limit_lam_error`` of the limit point the step passed (NaN where it passed none)."""
    lp = result.timings.get("limit_point")
    return dict(limit_lam=lp["lam"] if lp else float("nan"), limit_lam_error=lp["lam_error"] if lp else float("nan"))


def linear_solve(problem, lam=1.0, callback=None):
    """One linear solve about the reference state: the ``linearised`` effect sets (:func:`solve` calls it).

    Solves K₀ u = f with K₀ the tangent at U = 0 without load stiffness and f the loads at ``lam`` (nodal
    loads, end moments as their forces on the reference chord); prescribed values at ``lam`` enter by lifting,
    f − K₀ u_p, and the constrained solve of :meth:`Problem.solve_linear`.  The solved StepResult holds the
    linear model's quantities: energies ½ d_eᵀ K₀,e d_e by role and term (:meth:`Problem.linear_forces`),
    external potential −f·u, ``f_int`` = K₀ u (so reactions read as in nonlinear runs), residual norms before
    and after the solve, and timings.  ``callback(result)`` is called with each StepResult.

    Returns [reference state, solved state] as StepResults (steps 0 and 1).
    """
    problem.check_supported()
    t0 = time.perf_counter()
    U = np.zeros((problem.n_nodes, 4))
    out = problem.evaluate(U, lam, order=1)
    f = out["f_int"] - out["residual"]  # the loads at λ (f_int vanishes at the stress-free reference)
    ref = StepResult(0, 0.0, U, 0, [], out["energy"], 0.0, out["f_int"], 0.0)
    if callback:
        callback(ref)
    problem.evaluate(U, 0.0, order=2)  # K₀ into problem.A
    u_p = problem.dofs(problem.impose(U, lam))
    rhs = f - problem.linear_forces(u_p)[0] if np.any(u_p) else f
    t1 = time.perf_counter()
    u = u_p + problem.solve_linear(rhs)
    t2 = time.perf_counter()
    f_int, energy = problem.linear_forces(u)
    hist = [np.linalg.norm(rhs[problem.free]), np.linalg.norm((f_int - f)[problem.free])]
    t3 = time.perf_counter()
    res = StepResult(1, lam, problem.nodal(u), 1, hist, energy, -f @ u, f_int, t3 - t0,
                     dict(kernel_assembly=t1 - t0 + t3 - t2, solve=t2 - t1))
    if callback:
        callback(res)
    return [ref, res]
