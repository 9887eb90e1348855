"""Nonlinear solvers: load stepping by energy minimisation, arc-length continuation, one linear solve.

Load factor λ scales every load and every prescribed value of the scene.  Under displacement control (the
driving DOFs prescribed) and dead loads, each load step of :func:`solve` minimises the total potential
energy Π over the free DOFs by Newton's method on the exact Hessian with inertia correction, a watchdog and
a line search (:func:`minimise`); it accepts only stable equilibria (the Hessian's inertia, from its LDLᵀ factorisation, has no negative pivot),
so a structure that loses stability snaps through to the stable branch that the energy leads to.  Arc-length
continuation (Crisfield's cylindrical constraint) follows load-controlled scenes through limit points, where
the unstable branch is the answer.
"""
import math
import numbers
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
    """Convergence and step control of :func:`minimise`, :func:`solve` and :func:`arc_length`.

    Convergence criteria (``criterion``); every one also requires, in :func:`minimise`, a stable state (no
    negative pivot of the unshifted Hessian):

    * ``"tight"`` (default, for single beams): ‖R_free‖₂ ≤ rtol · max(‖f_int‖₂, ‖loads‖₂), or below the
      round-off floor 1e3 · ε · ‖Σ|f_e|‖₂ of the assembled element forces, or a last update
      max|du| ≤ utol · (model size) once the residual has stalled at round-off.
    * ``"energy"`` (for networks, :meth:`for_networks`): junction arcs and strips are ~1e10 times stiffer
      than the fibres' bending, so rounding the coordinates (ε|x|) puts a noise floor on R far above any
      fixed relative tolerance.  The noise is self-equilibrated per element (it moves neither the solution
      nor the face reactions), so the step ends when (a) |du_k·R_k| ≤ ``etol`` · |du_0·R_0| (Bathe's energy
      criterion: round-off in stiff directions contributes R²/K and drops out; du_k is applied), or (b)
      ‖R_free‖ ≤ rtol · ‖f_int‖, or (c) ‖R_free‖ ≤ ``noise_factor`` × the residual noise (the change of R
      under a random 1-ulp perturbation of the coordinates, measured once per step) on ``noise_hits``
      consecutive iterations after the first correction; (a) and (c) only while the residual carries no net
      force (its sum over the free translations within 1e-8 of the sum of |reactions|: the noise is
      self-equilibrated, a net force is not — it is the faces' imbalance).
    * ``"paper"``: the reference code's ratios (formulation.md §8): max|R_free| / ‖f_int‖₂ < 5e-3 and
      max|du| / max|U − U_prev| < 1e-2 on translations — loose: for comparisons with the reference code only.

    ``max_iter``: a cap on the iterations of one step.  A step fails (and is cut back: halved, at most
    ``max_cuts`` times in a row) where no descent is left — no step lowers Π beyond its round-off, or the
    lowest Π of the iterates has not fallen beyond its round-off in the last 50 iterations — or at the cap;
    after a success the increment grows by ``growth`` up to the nominal one.  ``predictor``: secant
    extrapolation from the last two converged steps (kept only if it does not raise the total energy).

    ``rebase``: after each converged step (:func:`solve`, :func:`arc_length`), when a tangent has turned past
    this cosine from its frame's, all frames are rebased onto the current directors
    (:meth:`Problem.update_frames`).  The default 1 rebases after every step: Bauer's frame is singular
    at t = −T (a fibre folding back) and objective only to first order (a rigid rotation by φ with the
    twists relaxed stores spurious energy ∝ φ⁶ in curved junction arcs); rebased every step, the frame
    follows the deformation and both go (a rotation in n steps stores n² times one step's, ∝ n⁻⁴).  The
    price: answers depend on the load path at the level of the discretisation error.  ``None`` keeps the
    reference frames (path independent).

    ``mixed`` (:meth:`for_networks`: True; with the energy criterion only): the free Newton steps of
    :func:`minimise` far from convergence take the mixed-integration-point tangent (Magisano, Leonetti &
    Garcea 2017: the Hessian with the stresses of the strains linearised at the previous iterate;
    :meth:`Problem.evaluate`).  A Newton step that rotates a slender fibre (or a floppy cluster of them)
    along its tangent stretches it to second order; the exact Hessian then carries that spurious stress in
    its geometric part, the mixed one does not.  Where the mixed tangent shows a negative pivot, and
    wherever a state might be accepted, the exact Hessian is evaluated and factorised instead, so every
    inertia the minimiser acts on or certifies is the Hessian's.
    """

    rtol: float = 1e-10
    utol: float = 1e-12  # negligible update, relative to the model size (and in radians for twists)
    criterion: str = "tight"
    etol: float = 1e-14
    noise_factor: float = 10.0
    noise_hits: int = 2
    max_iter: int = 30
    max_cuts: int = 8
    growth: float = 2.0
    predictor: bool = True
    rebase: float = 1.0
    stable: bool = True
    mixed: bool = False

    def __post_init__(self):
        if self.criterion not in ("tight", "paper", "energy"):
            raise ValueError(f"unknown convergence criterion {self.criterion!r}; use 'tight', 'paper' or 'energy'")
        for name in ("rtol", "etol"):
            v = getattr(self, name)
            if not (0 < v < 1):
                raise ValueError(f"{name} must lie in (0, 1), got {v}")
        for name in ("max_iter", "max_cuts", "noise_hits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < (0 if name == "max_cuts" else 1):
                raise ValueError(f"{name} must be an integer >= {0 if name == 'max_cuts' else 1}, got {v!r}")
        if not self.growth >= 1:
            raise ValueError(f"growth must be >= 1, got {self.growth}")
        for name in ("stable", "mixed"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.mixed and self.criterion != "energy":
            raise ValueError(f"mixed (the mixed-integration-point tangent) works with the energy criterion only "
                             f"(its tests of a state to accept); got criterion {self.criterion!r}")
        if self.rebase is not None and not (-1 < self.rebase <= 1):
            raise ValueError(f"rebase must be None or a cosine in (-1, 1], got {self.rebase}")

    @classmethod
    def for_networks(cls, **kw):
        """Settings for fibre networks: the energy criterion (at its verification strictness: etol = 1e-14,
        two noise hits), up to 1000 iterations per step while Π keeps falling (a snap-through of a part of
        the network is followed downhill within the step: cutting the increment would discard that descent
        and meet the same snap again), 10 cut-backs, the mixed-integration-point tangent."""
        return cls(**{**dict(criterion="energy", max_iter=1000, max_cuts=10, mixed=True), **kw})


@dataclass
class StepResult:
    """One converged step: load factor, nodal state (n_nodes, 4), iterations, residual history, energies
    (by role and term, see Problem.energy_by_role), external potential, internal force vector, wall time,
    and ``timings``: seconds in ``kernel_assembly``, ``solve``, ``noise``; ``criterion``: the test that ended
    the step; ``factorisations``, ``line_search`` (backtracks), ``negative_pivots`` (of the Hessian's
    LDLᵀ factorisation at the accepted state, zero pivots counted too: 0, a stable equilibrium, by
    construction), ``negative_pivots_max`` (the most met on the step's iterates), ``shifted`` (iterations
    whose step needed an inertia correction), ``mixed`` (evaluations with the mixed-integration-point
    tangent), ``mixed_redone`` (states evaluated again with the Hessian: a mixed tangent with a negative
    pivot, or a state that could end the step); from :func:`solve` also ``released`` (energy the step
    released: the work of the prescribed displacements and loads, trapezoidal, minus the change of stored
    energy — O(Δλ³) on a smooth stable path, the energy of the jump at a snap-through), ``snap`` (1 where
    the step lost stability on the way: negative pivots met and energy released beyond 1e-8 of the stored
    energy), ``tangent_reversal``: Problem.tangent_reversal before the
    frames were rebased; ``rebased``: Gauss points rebased after the step; ``failed_tries``,
    ``failed_iterations``, ``failed_seconds``, ``failed_errors``: the attempts at larger increments that
    failed on the way to this step (cut back), their iterations, wall time and messages; ``seconds`` is the
    wall time of the step, its failed attempts included)."""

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
        return du is not None and it >= 1 and np.abs(du).max() <= opt.utol * problem.length_scale
    if it < 1 or du is None:
        return False
    tr = [i for i, c in enumerate(problem.comps) if c < 3]
    fi = out["f_int"].reshape(problem.n_nodes, problem.bs)[:, tr]
    ri = out["residual"].copy()
    ri[problem.fixed] = 0.0
    ri = ri.reshape(problem.n_nodes, problem.bs)[:, tr]
    dU = np.abs(problem.dofs(U) - problem.dofs(U_prev)).reshape(problem.n_nodes, problem.bs)[:, tr].max()
    dd = np.abs(du.reshape(problem.n_nodes, problem.bs)[:, tr]).max()
    return np.abs(ri).max() / max(np.linalg.norm(fi), 1e-300) < 5e-3 and dd / max(dU, 1e-300) < 1e-2


def _total(out):
    return float(out["energy"].sum() + out["external"])


def _noise(problem, U, lam, out):
    """Round-off scales at state U: (‖ΔR_free‖, |ΔΠ|) under a random 1-ulp relative perturbation δ of the
    coordinates (translations); ΔΠ is the second difference ½(Π(U+δ) + Π(U−δ)) − Π(U), free of the first-
    order change g·δ, so it measures the rounding of the energy itself."""
    X = problem.scene.model.X
    rng = np.random.default_rng(0)
    d = np.zeros_like(U)
    d[:, :3] = (np.abs(X) + np.abs(U[:, :3])) * np.finfo(float).eps * rng.uniform(-1, 1, X.shape)
    plus = problem.evaluate(U + d, lam, order=1)
    minus = problem.evaluate(U - d, lam, order=0)
    r = float(np.linalg.norm((plus["residual"] - out["residual"])[problem.free]))
    return r, abs(0.5 * (_total(plus) + _total(minus)) - _total(out))


_BALANCE = 1e-8  # net force on the free DOFs, relative to the sum of the reactions, that the energy criterion allows


def _balanced(problem, out):
    """Whether the residual on the free DOFs carries no net force (each translation component's sum within
    _BALANCE of the sum of |reactions|): round-off noise in the stiff junctions is self-equilibrated element
    by element, a residual that is not is a force the state has not balanced yet (the faces' balance)."""
    if not len(problem.fixed):
        return True
    tr = [i for i, c in enumerate(problem.comps) if c < 3]
    r = out["residual"].copy()
    r[problem.fixed] = 0.0
    net = np.abs(r.reshape(problem.n_nodes, problem.bs)[:, tr].sum(axis=0)).max()
    return net <= _BALANCE * float(np.abs(out["f_int"][problem.fixed]).sum())


def _energy_tests(problem, out, rn, noise, p, e0, opt, it, first_e):
    """The energy criterion's tests at an iterate with residual norm ``rn`` and step p: (residual small
    against ‖f_int‖, residual at the noise floor, |gᵀp|, |gᵀp| tiny against the step's first e0); the noise
    floor and the tiny update count only while the residual carries no net force (:func:`_balanced`)."""
    small = rn <= opt.rtol * max(np.linalg.norm(out["f_int"]), out["load_norm"])
    e = abs(float(p @ out["residual"]))
    hit = rn <= opt.noise_factor * noise and it >= 1
    tiny = e0 is not None and e <= opt.etol * e0 and it > first_e
    if (hit or tiny) and not _balanced(problem, out):  # a net force on the free DOFs is no round-off noise
        hit = tiny = False
    return small, hit, e, tiny


_MIXED_TAIL = 1e-7  # a step's free Newton trials take the mixed tangent while |gᵀp| > this × the first |gᵀp|
_DELTA_0 = 1e-4     # the first inertia-correction shift δ (× each DOF's stiffness, Problem.shift_scale) while
                    # none is known (IPOPT's first_hessian_perturbation)
_DELTA_MIN = 1e-20  # the smallest shift tried (IPOPT's min_hessian_perturbation)
_DELTA_MAX = 1e6    # a shift beyond this means no descent is possible


def _corrected_step(problem, g, memory, correct=True, give_up=False):
    """The step p of (K + δS) p = −g (S of :meth:`Problem.shift`) with δ = 0 if K is positive definite, else
    the smallest δ of the sequence δ₀ = max(memory/3, _DELTA_MIN), 8ⁱδ₀ (while no shift is known, memory = 0:
    δ₀ = _DELTA_0, 100ⁱδ₀) that makes K + δS positive definite: the inertia correction of Wächter & Biegler
    (2006, §3.1, Algorithm IC with their constants δ̄₀ = 1e-4, δ_min = 1e-20, κ⁻ = 1/3, κ⁺ = 8,
    κ̄⁺ = 100).
    The floor must lie below the soft modes' eigenvalues (those of a network's floppy clusters are ~1e-13 of
    their DOFs' stiffness): a shift above them damps their Newton steps to gradient steps.  Read from the
    LDLᵀ factorisation's pivots (``correct=False``: Newton's step, δ = 0 whatever the inertia; −1 negative
    pivots for an unsymmetric tangent, which has none).  A zero pivot counts as a negative one: K is not
    positive definite.  Returns (p, δ, non-positive pivots of K itself, factorisations)."""
    delta, n, neg0 = 0.0, 0, None
    while True:
        if delta > 0:
            problem.shift(delta)
        inertia = problem.factorise(inertia=correct or problem.symmetric)
        # non-positive pivots (a zero pivot: K is singular, and the solve with it meaningless); −1 for an
        # unsymmetric tangent, which has no inertia
        neg = -1 if inertia is None else inertia[0] + inertia[1]
        n += 1
        neg0 = neg if neg0 is None else neg0
        if neg == 0 or not correct:
            return problem.solve_linear(g), delta, neg0, n
        if give_up:  # K is indefinite and the caller takes no corrected step here: (None, 0, neg0, 1)
            return None, 0.0, neg0, n
        if delta >= _DELTA_MAX:
            raise FloatingPointError(f"the Hessian stays indefinite up to the shift {delta:.1e} × its "
                                     "diagonal")
        delta = ((max(memory / 3, _DELTA_MIN) if memory else _DELTA_0) if delta == 0
                 else (8 if memory else 100) * delta)


def _negative_curvature(problem, S, delta, n_iter=8):
    """A direction v of negative curvature of K (vᵀKv < 0) by inverse iteration v ← (K + δS)⁻¹ S v, which
    converges to the eigenvector of the most negative generalised eigenvalue μ₁ of K v = μ S v at the rate
    (μ₁ + δ)/(μ₂ + δ).  ``delta`` makes K + δS positive definite (:func:`_corrected_step`), but may exceed −μ₁
    by a factor of 8 or more, and with soft modes μ₂ ≈ 0 the rate is then near 1.  So δ is first narrowed to
    within 25 % of −μ₁ by spectrum slicing (Sylvester's law of inertia: K + mS has a negative pivot iff
    m < −μ₁; bisection on log m, Parlett 1998, §3.3); the rate is then ≤ 0.25 (μ₂ ≥ 0).  Returns (v, vᵀKv,
    factorisations) with vᵀSv = 1, or (None, 0, factorisations) if no negative curvature was found."""
    lo, hi, last, n = 0.0, delta, delta, 0  # (K + δS is factorised on entry)
    while hi > 1.25 * lo and hi > _DELTA_MIN and n < 12:
        last = m = math.sqrt(lo * hi) if lo > 0 else hi / 8
        problem.shift(m)
        n += 1
        if sum(problem.factorise()):  # (a zero pivot: m = −μ₁ to round-off)
            lo = m
        else:
            hi = m
    if last != hi:  # the last shift factorised was an indefinite one
        problem.shift(hi)
        n += 1
    rng = np.random.default_rng(1)
    v = rng.standard_normal(problem.n_dofs) * (S > 0)
    v /= math.sqrt(v @ (S * v))
    curv = 0.0
    for _ in range(n_iter):
        w = problem.solve_linear(S * v)
        nw = math.sqrt(w @ (S * w))
        curv = (w @ (S * v)) / nw**2 - hi  # Rayleigh quotient of K: (K + δS) w = S v
        v = w / nw
    return (v, curv, n) if curv < 0 else (None, 0.0, n)


def minimise(problem, U0, lam, opt, U_prev=None, history=None):
    """A stable equilibrium at fixed λ: the total potential energy Π minimised over the free DOFs from
    ``U0`` (prescribed values imposed first), by Newton's method with inertia correction and a line search
    on the exact Hessian K (Wächter & Biegler 2006, §3.1; Nocedal & Wright §3.4).

    Each iteration factorises K (LDLᵀ, :meth:`Problem.factorise`); where its inertia shows a negative (or
    zero) pivot, K + δS with the smallest δ that makes it positive definite (:func:`_corrected_step`).  The
    step p = −(K + δS)⁻¹g is then a direction of descent, and a backtracking line search takes the first α
    of 1, α₁, α₂, … (each from a quadratic interpolation, :func:`_line_search`) for which Π falls by at least
    1e-4 α |gᵀp| (Armijo; up to the energy's round-off, :func:`_noise`).  Where K is positive definite and
    the full step lowers Π, the iteration is Newton's.
    The criteria of ``opt`` end it only at a state whose K has no negative pivot (a stable equilibrium); at
    a stationary point that is not stable (a saddle) the step goes along a direction of negative curvature
    (:func:`_negative_curvature`; Moré & Sorensen 1979) as far as Π keeps falling.  Where Π does not fall
    along it beyond the energy's round-off the step fails (a mode of zero curvature to round-off, as the
    out-of-plane modes of a planar scene in spatial kinematics can be: run such scenes with their inferred
    planar effect set, or with ``stable=False``).
    Between line searches, Newton's full steps are taken while K is positive definite, Π checked only
    against the last reference state (the watchdog technique, Chamberlain et al. 1982): rotations make
    Newton's steps raise Π on their way to the solution, and an Armijo test at every step would cut them
    down to crawling.  Going back, the iteration takes the line-search step along the reference's own Newton
    step, whose factorisation and energy at α = 1 are already known (the states in between are dropped at
    once where their Hessian turns indefinite, before any inertia correction there).  After a line-search
    step (sufficient decrease from the reference) the watchdog starts again from the point it reached.

    With ``opt.mixed`` the free Newton steps above the quadratic tail (|gᵀp| above _MIXED_TAIL of the step's
    first) take the mixed-integration-point tangent (:meth:`Problem.evaluate`); where it shows a negative
    pivot, and at a state that could end the step, the state is evaluated and factorised again with the
    Hessian, whose inertia alone is acted on and certifies.

    Returns (U, out, iterations, residual norms, timings) — ``timings["criterion"]`` names the test that
    ended the iterations — or raises FloatingPointError (no descent left: no step lowers Π beyond its
    round-off, or its lowest value over the iterates has not fallen in _PROGRESS iterations; a reference
    state or the result that collapses an element, :func:`_admissible`; ``opt.max_iter`` iterations; NaN).
    The residual norms are appended to ``history`` (a list, if given) as they are computed.
    """
    U = problem.impose(U0, lam)
    U_prev = U0 if U_prev is None else U_prev
    hist = [] if history is None else history
    t = dict(kernel_assembly=0.0, solve=0.0, noise=0.0, factorisations=0, line_search=0, negative_pivots=0,
             negative_pivots_max=0, shifted=0, mixed=0, mixed_redone=0)
    energy = opt.criterion == "energy"
    # when imposing the prescribed values moved the start (the grips' jump at the first step of a run), the
    # first update's energy is the jump's, not the step's: the energy criterion is relative to the second's
    jump = float(np.abs(problem.dofs(U) - problem.dofs(np.asarray(U0, dtype=float))).max(initial=0.0))
    first_e = 1 if jump > 1e-12 * problem.length_scale else 0
    e0, low, memory, du = None, 0, 0.0, None  # du: the last update, if a full Newton step
    dec0 = None  # the first Newton decrement |gᵀp| of the step (the mixed tangent's switch)

    def evaluate(V, order=2, mixed=False):
        t0 = time.perf_counter()
        o = problem.evaluate(V, lam, order=order, mixed=mixed)
        t["kernel_assembly"] += time.perf_counter() - t0
        t["mixed"] += o["mixed"]
        return o

    def newton_step(U, out, back):
        """The (corrected) Newton step at U with the tangent held; where that is the mixed one and shows a
        negative pivot, the Hessian's instead (U evaluated again: the same energy and residual).  Returns
        (out, p, δ, negative pivots)."""
        while True:
            t0 = time.perf_counter()
            p, delta, neg0, nf = _corrected_step(problem, -out["residual"], memory, opt.stable, give_up=back)
            t["solve"] += time.perf_counter() - t0
            t["factorisations"] += nf
            if not (out["mixed"] and neg0 != 0):
                return out, p, delta, neg0
            out = evaluate(U)
            t["mixed_redone"] += 1

    def done(U, out, it, how):
        if U is not ref.U:  # (a reference state was checked when it became one)
            _admissible(problem, U)
        t["criterion"] = how
        return U, out, it, hist, t

    out = evaluate(U)
    t0 = time.perf_counter()
    noise, e_noise = _noise(problem, U, lam, out)
    e_tol = 10 * e_noise + 1e2 * np.finfo(float).eps * float(np.abs(out["energy"]).sum() + abs(out["external"]))
    t["noise"] += time.perf_counter() - t0
    # the watchdog (Chamberlain et al. 1982): Newton steps are taken in full while the Hessian is positive
    # definite, Π checked only against the last reference state; after _WATCHDOG steps without sufficient
    # decrease, or where the Hessian turns indefinite, the iteration goes back to the reference and takes a
    # line-search step along the reference's own Newton step, whose end is the next reference
    ref = _Reference(U, _total(out))
    low_E, low_it = ref.E, 0  # the lowest Π met, and where: the step's progress
    for it in range(opt.max_iter + 1):
        if ref.U is U:  # a reference state (the start, or a sufficient decrease): inside the admissible set
            _admissible(problem, U)
        E_it = _total(out)
        if E_it < low_E - e_tol:
            low_E, low_it = E_it, it
        elif it - low_it > _PROGRESS:
            raise FloatingPointError(f"no descent in {_PROGRESS} iterations: the lowest Π met has not fallen by "
                                     f"more than its round-off {e_tol:.2e} (residuals "
                                     f"{['%.2e' % h for h in hist[-3:]]}, noise {noise:.2e})")
        g = out["residual"]
        rn = float(np.linalg.norm(g[problem.free]))
        if not np.isfinite(rn):
            raise FloatingPointError("residual is NaN/inf")
        hist.append(rn)
        # away from the reference (no sufficient decrease yet), an indefinite Hessian sends the iteration back
        # to the reference at once: the inertia correction's step here would not be taken
        back = opt.stable and ref.U is not U
        out, p, delta, neg0 = newton_step(U, out, back)
        tests = None  # the energy criterion's tests of (out, p), once computed
        if out["mixed"] and p is not None:  # (mixed: the energy criterion)
            tests = small, hit, _, tiny = _energy_tests(problem, out, rn, noise, p, e0, opt, it, first_e)
            if small or tiny or (hit and low + 1 >= opt.noise_hits):  # a state that may be accepted is
                out = evaluate(U)  # certified by the Hessian's own inertia
                t["mixed_redone"] += 1
                out, p, delta, neg0 = newton_step(U, out, back)
                tests = None
        memory = delta if delta > 0 else memory
        t["negative_pivots"], t["negative_pivots_max"] = neg0, max(t["negative_pivots_max"], neg0)
        if p is None:  # back to the reference, a line-search step along its Newton step
            U, out = _line_search(problem, ref.U, ref.p, ref.E, ref.slope, e_tol, t, evaluate, ref.E_full)
            du, ref = None, _Reference(U, _total(out))
            continue
        t["shifted"] += delta > 0
        stable = neg0 == 0 or not opt.stable
        if energy:
            small, hit, e, tiny = tests or _energy_tests(problem, out, rn, noise, p, e0, opt, it, first_e)
            low = low + 1 if hit else 0
            if e0 is None and it >= first_e:
                e0 = e
            if stable and (small or low >= opt.noise_hits):
                return done(U, out, it, "residual" if small else "noise")
            stationary = small or low >= opt.noise_hits or tiny
        else:
            stationary = _converged(problem, out, du, U, U_prev, lam, it, opt)
            if stationary and stable:
                return done(U, out, it, opt.criterion)
            tiny = False
        if it == opt.max_iter:
            break
        E0 = E_it
        if stationary and not stable:  # a saddle: leave it along negative curvature
            t0 = time.perf_counter()
            v, curv, nf = _negative_curvature(problem, problem.shift_scale(), delta)
            t["solve"] += time.perf_counter() - t0
            t["factorisations"] += nf
            if v is None:
                raise FloatingPointError(f"a stationary point with {neg0} negative pivots and no direction "
                                         "of negative curvature found")
            U, out = _curvilinear(problem, U, lam, v if v @ g <= 0 else -v, E0, e_tol, t)
            low, e0, du, ref = 0, None, None, _Reference(U, _total(out))
            continue
        if not opt.stable:  # Newton's iteration
            U, du = problem.nodal(problem.dofs(U) + p, U), p
            out = evaluate(U, order=1 if tiny else 2)
            if tiny:
                return done(U, out, it + 1, "energy")
            continue
        slope = float(p @ g)  # gᵀp < 0
        if ref.U is U and ref.p is None:  # at the reference: its Newton step
            ref.p, ref.slope = p, slope
        if stable and delta == 0:  # a free Newton step; Π is checked against the reference's only
            trial = problem.nodal(problem.dofs(U) + p, U)
            dec0 = -slope if dec0 is None else dec0
            try:
                o = evaluate(trial, order=1 if tiny else 2, mixed=opt.mixed and -slope > _MIXED_TAIL * dec0)
                E = _total(o)
            except FloatingPointError:
                o, E = None, math.inf
            if ref.U is U:
                ref.E_full = E
            if ref.decreased(E, e_tol):  # sufficient decrease: the new reference
                ref = _Reference(trial, E)
            elif np.isfinite(E) and ref.free + 1 < _WATCHDOG:
                ref.free += 1
            else:  # back to the reference, a line-search step from there
                U, out = _line_search(problem, ref.U, ref.p, ref.E, ref.slope, e_tol, t, evaluate, ref.E_full)
                du, ref = None, _Reference(U, _total(out))
                continue
            if tiny:
                return done(trial, o, it + 1, "energy")
            U, out, du = trial, o, p
            continue
        # indefinite at the reference: a line-search step along the corrected step, whose end (a sufficient
        # decrease) is the next reference
        U, out = _line_search(problem, U, p, E0, slope, e_tol, t, evaluate)
        du, ref = None, _Reference(U, _total(out))
    raise FloatingPointError(f"no convergence in {len(hist) - 1} iterations (residuals "
                             f"{['%.2e' % h for h in hist[-3:]]}, noise {noise:.2e})")


@dataclass
class _Reference:
    """The watchdog's reference state U and its Π (``E``); its Newton step ``p`` and slope gᵀp once computed,
    Π at U + p (``E_full``) once evaluated, and the free steps taken since."""

    U: np.ndarray
    E: float
    p: np.ndarray = None
    slope: float = None
    E_full: float = None
    free: int = 0

    def decreased(self, E, e_tol):
        """Whether Π = E is a sufficient decrease on the reference (Armijo on its Newton slope)."""
        return E <= self.E + 1e-4 * self.slope + e_tol


def _line_search(problem, U, p, E0, slope, e_tol, t, evaluate, E_full=None):
    """The backtracking line search from U (energy E0) along the descent direction p (slope gᵀp < 0): the
    first α of 1, α₁, α₂, … with Π(U + αp) ≤ E0 + 1e-4 α gᵀp + e_tol (Armijo, up to the energy's round-off),
    each α the minimiser of the quadratic through Π(0), its slope and the last Π(α), kept within [α/10, α/2]
    (Nocedal & Wright, eq. 3.57; the safeguards of Dennis & Schnabel, A6.3.1).  ``E_full``: Π(U + p) if known
    (it is then not evaluated again).  The first trial is evaluated to order 2 (it is usually taken), later
    ones to order 0 and the one taken again to order 2.  Returns (the state reached, its evaluation)."""
    u, alpha, E = problem.dofs(U), 1.0, E_full
    for k in range(31):
        trial = problem.nodal(u + alpha * p, U)
        if E is None:
            try:
                o = evaluate(trial, order=2 if k == 0 else 0)
                E = _total(o)
            except FloatingPointError:
                E = math.inf
        else:
            o = None
        if E <= E0 + 1e-4 * alpha * slope + e_tol:
            break
        curv = E - E0 - slope * alpha  # the quadratic's curvature × α²/2
        a = -slope * alpha ** 2 / (2 * curv) if np.isfinite(E) and curv > 0 else 0.5 * alpha
        alpha, E = min(max(a, 0.1 * alpha), 0.5 * alpha), None
    else:
        raise FloatingPointError(f"no step along the descent direction lowers the energy (|gᵀp| = {-slope:.2e}, "
                                 f"energy round-off {e_tol:.2e})")
    t["line_search"] += k
    if o is None or k > 0:
        o = evaluate(trial)
    return trial, o


_MIN_STRETCH = 1e-2  # the admissible iterates: a centreline stretch |x'|/|A1| of at least this everywhere


def _admissible(problem, U):
    """Raise FloatingPointError where state U collapses a beam, fibre or arc element: a centreline stretch
    |x'|/|A1| below _MIN_STRETCH at a Gauss point (:meth:`Problem.min_stretch`, which says why such states
    are outside the beam theory; the measurements behind the bound: docs/solver.md, item 5)."""
    lo, patch = problem.min_stretch(U)
    if lo < _MIN_STRETCH:
        raise FloatingPointError(f"the iterate collapses an element of patch {patch}: centreline stretch "
                                 f"|x'|/|A1| = {lo:.6g} < {_MIN_STRETCH:g} (the beam needs x' ≠ 0)")


_WATCHDOG = 10  # free Newton steps without sufficient decrease before the watchdog goes back
_PROGRESS = 50  # iterations without a new lowest Π (beyond its round-off) before a step counts as failed


def _curvilinear(problem, U, lam, v, E0, e_tol, t):
    """U + α v for the α with the lowest total energy Π among α = α₀·2ᵏ (α₀: a translation of 1e-8 of the
    model size), doubling until Π rises again above its lowest value (v a direction of negative curvature:
    Π falls as α² at first, below the energy's round-off e_tol for the smallest α).  Returns the state and
    its order-2 evaluation; FloatingPointError if no α lowers Π by more than its round-off."""
    u = problem.dofs(U)
    tr = [i for i, c in enumerate(problem.comps) if c < 3]
    scale = np.abs(v.reshape(problem.n_nodes, problem.bs)[:, tr]).max()
    alpha = 1e-8 * problem.length_scale / max(scale, 1e-300)
    best, E_best = None, E0
    for _ in range(60):
        trial = problem.nodal(u + alpha * v, U)
        t0 = time.perf_counter()
        try:
            E = _total(problem.evaluate(trial, lam, order=0))
        except FloatingPointError:
            E = math.inf
        t["kernel_assembly"] += time.perf_counter() - t0
        if E < E_best:
            best, E_best = trial, E
        elif E > E_best + e_tol or not np.isfinite(E):
            break
        alpha *= 2
    if best is None or E_best >= E0 - e_tol:
        raise FloatingPointError("no step along the direction of negative curvature lowers the energy")
    t0 = time.perf_counter()
    out = problem.evaluate(best, lam, order=2)
    t["kernel_assembly"] += time.perf_counter() - t0
    return best, out


def _safeguarded(problem, secant, U_start, lam):
    """The secant prediction, unless its total potential energy at λ exceeds that of the last converged
    state (both with the prescribed values at λ): a secant of displacements stretches parts that rotate
    (a roll-up under an end moment), and the minimiser then needs more iterations than from the last state;
    or unless it collapses an element (:func:`_admissible`)."""
    def energy(U):
        try:
            V = problem.impose(U, lam)
            E = _total(problem.evaluate(V, lam, order=0))  # (raises on NaN first)
            _admissible(problem, V)
            return E
        except FloatingPointError:
            return np.inf
    return secant if energy(secant) <= energy(U_start) else U_start


def _released(problem, old, new):
    """Energy released by the step old → new (StepResults): the work of the reactions on the prescribed
    DOFs and of the loads, by the trapezoidal rule, minus the change of the stored energy."""
    du = problem.dofs(new.U) - problem.dofs(old.U)
    fixed = problem.fixed
    work = 0.5 * float((old.f_int[fixed] + new.f_int[fixed]) @ du[fixed])
    work += 0.5 * (old.lam + new.lam) * float(problem.f_ext @ du)
    return work - float(new.energy.sum() - old.energy.sum())


def solve(problem, n_steps=10, lam_end=1.0, options=None, callback=None, U0=None, lam0=0.0, history=None):
    """Load stepping from λ = ``lam0`` to ``lam_end`` in nominally ``n_steps`` equal steps, starting from
    state ``U0`` (default the reference state); each step a stable equilibrium by :func:`minimise`.

    A failed step (no convergence in ``options.max_iter`` iterations, NaN) is retried with half the
    increment, at most ``options.max_cuts`` times in a row and not below 1e-9 of the nominal increment;
    after a success the increment grows by ``options.growth`` up to the nominal one; the last step lands
    exactly on ``lam_end``.  ``callback(result)`` is called with each converged :class:`StepResult` before the
    next step starts (write results there).  A step that fails after every cut-back stops the run with
    :class:`ConvergenceError`, whose report holds the last converged step and λ, the residual norms of the
    last attempt (``residuals``) and of every attempt (``attempts``), the cut-backs and a ``suggestion``.

    ``history`` (restart): the StepResults of an earlier run to continue (from its step 0).  The run goes on
    from the last (its U and λ replace ``U0``), numbers its steps on from there and takes the secant
    predictor from the last two; ``n_steps`` and ``lam_end`` are those of the whole run (λ starts at the
    history's first step) and the next increment is regrown from the history's last one, so the increments,
    and with them the answers, are the uninterrupted run's.

    Returns the list of StepResults (including the initial state as step 0, or the history).  A linearised
    problem runs :func:`linear_solve` instead (``n_steps`` and ``options`` unused).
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
    dl, lam, cuts, attempts = dl_max, results[-1].lam, 0, []
    failed = []  # (iterations, seconds, error) of the attempts that failed since the last converged step
    if len(results) > 1:  # a restart regrows the last increment as the uninterrupted run does
        dl = np.sign(span) * min(abs(results[-1].lam - results[-2].lam) * opt.growth, abs(dl_max))
    t_step = None  # start of the first attempt at the next step
    while (lam_end - lam) * np.sign(span) > 1e-14 * abs(span):
        step = dl if abs(lam_end - lam) > abs(dl) * (1 + 1e-12) else lam_end - lam
        t0 = time.perf_counter()
        t_step = t0 if t_step is None else t_step
        U_start = results[-1].U
        guess = U_start
        if opt.predictor and prev is not None:
            guess = _safeguarded(problem, U_start + (step / (results[-1].lam - prev.lam)) * (U_start - prev.U),
                                 U_start, lam + step)
        attempt = []
        try:
            Un, out, its, hist, tim = minimise(problem, guess, lam + step, opt, U_start, history=attempt)
        except FloatingPointError as err:
            failed.append((max(len(attempt) - 1, 0), time.perf_counter() - t0, str(err)))
            attempts.append(dict(attempted_lambda=lam + step, error=str(err), residuals=attempt))
            cuts += 1
            if cuts <= opt.max_cuts and abs(step) / 2 > 1e-9 * abs(dl_max):
                dl = step / 2
                continue
            report = dict(last_converged_lambda=lam, last_converged_step=results[-1].step,
                          attempted_lambda=lam + step, error=str(err), cut_backs=cuts - 1, residuals=attempt,
                          attempts=attempts,
                          suggestion="use more load steps or iterations (NewtonOptions.max_iter), arc-length control "
                                     "to follow a load-controlled path through a limit point, or check supports "
                                     "(a free rigid-body mode makes the tangent singular)")
            raise ConvergenceError(f"step to lambda={lam + step:.6g} failed after {cuts - 1} cut-backs: {err}",
                                   report) from err
        lam += step
        tim.update(failed_tries=len(failed), failed_iterations=sum(f[0] for f in failed),
                   failed_seconds=sum(f[1] for f in failed), failed_errors=[f[2] for f in failed])
        cuts, attempts, failed = 0, [], []
        prev = results[-1]
        tim["tangent_reversal"] = problem.tangent_reversal(Un)
        res = StepResult(len(results), lam, Un, its, hist, out["energy"], out["external"], out["f_int"], 0.0, tim)
        tim["released"] = _released(problem, prev, res)
        tim["snap"] = int(tim["negative_pivots_max"] > 0 and tim["released"] > 1e-8 * abs(float(res.energy.sum())))
        tim["rebased"] = problem.update_frames(Un, opt.rebase, tim["tangent_reversal"])
        res.seconds, t_step = time.perf_counter() - t_step, None
        results.append(res)
        if callback:
            callback(res)
        dl = np.sign(span) * min(abs(step) * opt.growth, abs(dl_max))
    return results


def arc_length(problem, ds, n_steps, options=None, callback=None, lam_max=np.inf, U0=None, stop=None,
               limit_tol=1e-8):
    """Crisfield's cylindrical arc-length method for load-controlled scenes (no non-zero prescribed values):
    nodal loads, end moments and 3-D (dead or follower) end moments, all scaled by λ.  It is the solver for
    non-conservative scenes (3-D end moments: no potential, so no :func:`solve`): a step that would pass
    ``lam_max`` is replaced by a load-controlled Newton step from the last state that lands on it exactly.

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
            if lam < lam_max < lam_k:  # land on lam_max: a load-controlled Newton step instead
                Uk, du, it, out = _land(problem, results[-1].U, lam, ut, lam_max, opt, hist)
                lam_k = lam_max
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
    pred = du
    lam_k = lam0 + dlam
    corr = du
    for it in range(opt.max_iter + 1):
        Uk, out, done = _corrector_state(problem, U0, u0 + du, lam_k, corr, it, opt, hist)
        if done:
            if du @ pred <= 0:  # the corrector found the constraint's other intersection, behind the state
                raise FloatingPointError("the arc-length corrector turned back along the path")
            return Uk, lam_k, du, it, out, sgn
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


def _land(problem, U0, lam0, ut, lam1, opt, hist):
    """Newton at the fixed load factor ``lam1`` from the converged state (U0, λ0), predictor U0 + (λ1 − λ0) u_t.
    Returns (U, Δu, iterations, evaluate output); raises FloatingPointError when Newton fails."""
    u0 = problem.dofs(U0)
    du, corr = (lam1 - lam0) * ut, None
    for it in range(opt.max_iter + 1):
        Uk, out, done = _corrector_state(problem, U0, u0 + du, lam1, corr, it, opt, hist)
        if done:
            return Uk, du, it, out
        corr = problem.solve_linear(-out["residual"])
        du = du + corr


def _corrector_state(problem, U0, u, lam, corr, it, opt, hist):
    """Iteration ``it`` of a corrector from the converged state U0: the state of DOF vector u, evaluated at λ
    (tangent assembled), its residual norm appended to ``hist``; returns (U, out, converged after the last
    correction ``corr``).  Raises FloatingPointError on NaN, or when it is the last allowed iteration."""
    Uk = problem.nodal(u, U0)
    out = problem.evaluate(Uk, lam, order=2)
    rn = np.linalg.norm(out["residual"][problem.free])
    if not np.isfinite(rn):
        raise FloatingPointError("residual is NaN/inf")
    hist.append(rn)
    if it > 0 and _converged(problem, out, corr, Uk, U0, lam, it, opt):
        return Uk, out, True
    if it == opt.max_iter:
        raise FloatingPointError("no convergence")
    return Uk, out, False


def _refine_limit(problem, Uk, lam_k, du_k, ut_k, g_prev, opt, tol, max_trials=30):
    """The limit point passed by the step of increment ``du_k`` (n_dofs,) that ended at (Uk, λk) (see
    :func:`arc_length`): regula falsi on g(σ) = dλ/ds (along du_k) at the state an arc-length step of length
    σ back from Uk reaches; g(0) from the load tangent ``ut_k`` at Uk, g(|du_k|) = ``g_prev`` the step's
    slope at its start.  Returns the report dict of :func:`arc_length`."""
    t0 = time.perf_counter()

    def slope(ut, d):  # dλ/ds along d
        return (np.sign(ut @ d) or 1.0) / np.linalg.norm(ut)

    sa, fa = 0.0, slope(ut_k, du_k)  # the bracket: σ and g at its ends (fa, fb: Illinois-weighted)
    sb, fb = float(np.linalg.norm(du_k)), g_prev
    ga, gb = fa, fb  # their true values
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
        # dg/dσ (> 0 at a maximum) from the trial and the bracket end on the other side of the root
        gp = (g - (gb if np.sign(g) == np.sign(ga) else ga)) / (sig - (sb if np.sign(g) == np.sign(ga) else sa))
        # λ along the backward path: dλ/dσ = −g, so the stationary value is λ + g²/(2 g')
        cand = dict(lam=lam + g * g / (2.0 * gp), lam_state=lam, U=U)
        cand["lam_error"] = abs(cand["lam"] - lam)
        if best is None or cand["lam_error"] < best["lam_error"]:
            best = cand
        if best["lam_error"] <= tol * abs(lam):
            break
        if np.sign(g) == np.sign(ga):  # Illinois: halve the end kept twice in a row
            sa, fa, ga = sig, g, g
            fb, side = (fb * 0.5 if side == 1 else fb), 1
        else:
            sb, fb, gb = sig, g, g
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
