"""The discrete problem of a scene: energies, residuals and tangents on the DOFs of its effect set.

The state is a nodal array ``U`` (n_nodes, 4) = (u_x, u_y, u_z, θ), replicated on every rank; the DOFs of
the effect set are the columns ``comps`` of ``U``, numbered node-major (node i, component c at i·bs + c).
Each rank evaluates the elements it owns (see :mod:`isofin_fx.assembly`), residuals are summed over ranks
and the tangent is a distributed PETSc BAIJ matrix with one sparsity pattern for the whole run.
"""
import time
import weakref

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from . import assembly
from .couples import complex_jacobian
from .kernels import LIN, NO_LIN, centreline_extremes, element_kernel, rebase_frames
from .model import ROLES, element_groups
from .scene import EFFECTS, infer_effects, split_effects

_PETSC_CHOLESKY_MAX = 40_000  # DOFs up to which one process factorises by PETSc's sparse Cholesky (Problem)
_SHIFT_FLOOR = 1e-3  # the least shift scale of a DOF, × the median |K_ii| of its field (Problem.shift_scale)


class Problem:
    """Energy, residual and tangent of ``scene`` on the DOFs of its effect set.

    Parameters
    ----------
    scene : :class:`~isofin_fx.scene.Scene`.
    effects : effect set name, overriding the scene's (``None``: the scene's, or inferred); see
        :mod:`isofin_fx.scene`.  ``dof_set`` and ``linearised`` hold its two parts.
    n_gauss : Gauss points per knot span (default p + 1).
    comm : MPI communicator.
    prefix : PETSc options prefix of the linear solver.  A symmetric tangent is factorised as LDLᵀ
        (``pc_type cholesky``), whose inertia — the count of negative pivots, :meth:`factorise` — tells a
        stable state from an unstable one: on one process and up to ``_PETSC_CHOLESKY_MAX`` DOFs by PETSc's
        own sparse Cholesky (quotient minimum degree ordering) on an AIJ tangent that numba fills
        (:class:`~isofin_fx.assembly.CSRMatrix`), otherwise by MUMPS on the SBAIJ tangent (``factor``:
        "petsc" or "mumps").  On a 19 776-DOF network PETSc's took 17 ms per factorisation against MUMPS's
        44 ms, on 48 604 DOFs about the same, on 114 292 DOFs twice MUMPS's (docs/performance.md): for the
        fibre networks' chains of small fronts MUMPS's multifrontal overhead dominates until the fronts of
        larger networks grow.  An unsymmetric tangent (3-D end moments) goes to MUMPS's LU on BAIJ.

    ``timings`` accumulates wall time [s] over the problem's life: ``kernel`` (the element kernels of
    :meth:`evaluate`), ``assembly`` (the rest of :meth:`evaluate`: residual and tangent assembly, end
    moments) and ``solve`` (:meth:`solve_linear`: constraints, factorisation, solve); ``solves`` counts
    the linear solves, ``factorisations`` the factorisations (of which ``factor`` [s] is the time).

    The PETSc objects (tangent, vectors, the MUMPS factors) are freed by :meth:`close` (collective), at the
    end of a ``with Problem(...) as problem:`` block, or, on one process, when the Problem is
    garbage-collected: Debian's petsc4py 3.18 frees no PETSc object that Python drops (each Problem of a
    300-fibre network kept 22 MB), and under MPI freeing is collective, so there it is left to ``close``.
    """

    def __init__(self, scene, effects=None, n_gauss=None, comm=MPI.COMM_WORLD, prefix="isofin_"):
        if not scene.model.patches:
            raise ValueError("the model has no patches")
        if effects is not None:
            scene.effects = effects
        self.scene = scene
        self.effects, self.reason = infer_effects(scene)
        self.dof_set, self.linearised = split_effects(self.effects)
        self.comps = np.array(EFFECTS[self.dof_set], dtype=np.int64)
        self.bs = len(self.comps)
        self.comm = comm
        model = scene.model
        self.n_nodes = model.n_nodes
        self.length_scale = float(max(np.ptp(model.X, axis=0).max(), np.finfo(float).tiny))
        self._check_rotation_terms()
        # working copies: their frames are rebased with the kernel's (update_frames), the scene's stay
        self.couples = [c.copy() for c in scene.couples]
        self.joints = [j.copy() for j in model.joints]
        self.holds = [h.copy() for h in scene.holds]
        self.groups = element_groups(model, n_gauss)
        for g in self.groups:
            if self.dof_set in ("planar", "torsion-free"):
                g.coef[:, 3] = 0.0
            if self.dof_set == "cable":
                g.coef[:, 1:] = 0.0
        self.layout = assembly.create_layout(comm, self.n_nodes, self.bs, self._cell_groups())
        # non-conservative end moments (3-D dead and follower couples) have an unsymmetric load stiffness:
        # BAIJ and LU for them, LDLᵀ (with its inertia) otherwise: PETSc's on AIJ for one process and up to
        # _PETSC_CHOLESKY_MAX DOFs, MUMPS's on SBAIJ beyond (see the class docstring)
        self.symmetric = not self.couples
        self.factor = ("petsc" if comm.size == 1 and self.symmetric and self.n_dofs <= _PETSC_CHOLESKY_MAX
                       else "mumps")
        self._csr = assembly.create_csr_matrix(self.layout) if self.factor == "petsc" else None
        self.A = self._csr.A if self._csr else assembly.create_matrix(self.layout, symmetric=self.symmetric)
        self.b = assembly.create_vector(self.layout)
        self.x = self.b.duplicate()
        self._diagonal = self.A.createVecLeft()  # work Vec of shift()
        self.ksp = _direct_solver(comm, self.A, prefix, self.symmetric, self.factor)
        self._petsc = (self.ksp, self.A, self.b, self.x, self._diagonal)
        self._finalizer = weakref.finalize(self, _destroy, self._petsc) if comm.size == 1 else None
        if self._finalizer is not None:
            self._finalizer.atexit = False
        self.closed = False
        self._setup_constraints()
        self._moment_rank = self._block_ranks([(mo.prev, mo.end) for mo in scene.moments])
        self._couple_rank = self._block_ranks([c.nodes for c in self.couples])
        self._hold_rank = self._block_ranks([h.nodes for h in self.holds])
        # element buffers for this rank's elements of each group (layout.element_ranges)
        n_el = [hi - lo for lo, hi in self.layout.element_ranges[:len(self.groups)]]
        self._buffers = [dict(Ke=np.zeros((n,) + (self.bs * g.cells.shape[1],) * 2),
                              Fe=np.zeros((n, self.bs * g.cells.shape[1])), En=np.zeros((n, 3)))
                         for n, g in zip(n_el, self.groups)]
        # each of this rank's Gauss points' linearisation at the last evaluation with a residual (spatial
        # kernel), for the mixed-integration-point tangent (evaluate(..., mixed=True))
        self._lin = [np.zeros((n,) + g.wq.shape[1:] + (LIN,)) if self.dof_set == "spatial" else NO_LIN
                     for n, g in zip(n_el, self.groups)]
        # seconds in kernels and assembly (per evaluate), solve_linear (of which ``factor``: constraints +
        # factorisation), and the call counts
        self.timings = dict(kernel=0.0, assembly=0.0, evaluations=0, solve=0.0, solves=0, factor=0.0,
                            factorisations=0, rebased=0)

    @property
    def n_dofs(self):
        return self.n_nodes * self.bs

    def _cell_groups(self):
        """Global node arrays of the element groups, then (if any) of the rigid joints (4 nodes each)."""
        joints = [np.array([j.nodes for j in self.joints], dtype=np.int64)] if self.joints else []
        return [g.cells for g in self.groups] + joints

    def _check_rotation_terms(self):
        """3-D end moments and rigid joints need the twist DOF, except in a planar scene about z."""
        if not (self.scene.couples or self.scene.model.joints) or self.dof_set == "spatial":
            return
        if self.dof_set != "planar":
            raise ValueError(f"3-D end moments and rigid joints act on the rotation of a cross-section, which the "
                             f"effect set {self.effects!r} does not have (no twist DOF); use 'spatial'")
        for c in self.scene.couples:
            v = c.reference_moment()
            if np.linalg.norm(v[:2]) > 1e-14 * np.linalg.norm(v):
                raise ValueError(f"an end moment {v.tolist()} not about z in the planar effect set; use 'spatial'")

    def _local_dofs(self, nodes):
        """(rows of a node-major (len(nodes)·4) local array that are DOFs of the effect set, their DOF numbers)."""
        nodes = np.asarray(nodes, dtype=np.int64)
        rows = (np.arange(len(nodes))[:, None] * 4 + self.comps).ravel()
        return rows, (nodes[:, None] * self.bs + np.arange(self.bs)).ravel()

    def _add_block(self, nodes, K, local_cells=None):
        """Add the (4n, 4n) node-major block K of ``nodes`` (its effect-set rows and columns) to the tangent."""
        rows, _ = self._local_dofs(nodes)
        cells = (self.layout.global_to_local[np.asarray(nodes)] if local_cells is None else local_cells)
        assembly.add_element_matrices(self.A, np.asarray(cells, dtype=np.int32)[None],
                                      np.ascontiguousarray(K[np.ix_(rows, rows)])[None])

    def _internal_terms(self):
        """[(term, local cells or None)] of the rigid joints (this rank's chunk of their cell group) and the
        direction holds (on one rank each) that this rank evaluates."""
        out = []
        if self.joints:
            k = len(self.groups)
            lo, hi = self.layout.element_ranges[k]
            out += [(self.joints[i], self.layout.cells[k][i - lo]) for i in range(lo, hi)]
        return out + [(h, None) for i, h in enumerate(self.holds) if self.comm.rank == self._hold_rank[i]]

    def _rotation_terms(self, U, lam, order, f_int, f_abs, energy):
        """Rigid joints and the direction holds of oblique free-stretch clamps (internal: energy into role
        "strip", bending column; forces into f_int, f_abs; this rank's chunk of the joints, the holds on one
        rank) and 3-D end moments (returned: their nodal forces (n_dofs,) at λ = 1, all ranks; their
        tangent −λ ∂f/∂u on one rank) at state U."""
        X = self.scene.model.X
        for t, cells in self._internal_terms():
            x, th = X[t.nodes] + U[t.nodes, :3], U[t.nodes, 3]
            energy[ROLES.index("strip"), 1] += t.energy(x, th)
            if order >= 1:
                rows, dofs = self._local_dofs(t.nodes)
                ft = t.forces(x, th).ravel()[rows]
                np.add.at(f_int, dofs, ft)
                np.add.at(f_abs, dofs, np.abs(ft))
            if order >= 2:
                self._add_block(t.nodes, complex_jacobian(t.forces, x, th), cells)
        f_c = np.zeros(self.n_dofs)
        for i, c in enumerate(self.couples):
            x, th = X[c.nodes] + U[c.nodes, :3], U[c.nodes, 3]
            if order >= 1:
                rows, dofs = self._local_dofs(c.nodes)
                np.add.at(f_c, dofs, c.forces(x, th).ravel()[rows])
            if order >= 2 and self.comm.rank == self._couple_rank[i]:
                self._add_block(c.nodes, -lam * complex_jacobian(c.forces, x, th))
        return f_c

    def _setup_constraints(self):
        sc, pos = self.scene, {c: i for i, c in enumerate(self.comps)}
        dofs, vals = [], []
        for (node, c), v in sorted(sc.prescribed.items()):
            if c in pos:
                dofs.append(node * self.bs + pos[c])
                vals.append(v)
            elif v != 0.0:
                raise ValueError(f"node {node} component {c} is prescribed to {v} but the effect set "
                                 f"{self.effects!r} has no such DOF")
        self.fixed = np.array(dofs, dtype=np.int64)
        self.fixed_values = np.array(vals, dtype=float)
        self.free = np.setdiff1d(np.arange(self.n_dofs), self.fixed)
        self.f_ext = np.zeros(self.n_dofs)
        for (node, c), v in sc.forces.items():
            if v != 0.0 and (node, c) in sc.prescribed:
                raise ValueError(f"contradictory supports: a load on node {node} component {c}, which is "
                                 "prescribed (the load would only add to the reaction there)")
            if c in pos:
                self.f_ext[node * self.bs + pos[c]] += v
            elif v != 0.0:
                raise ValueError(f"a load on node {node} component {c} has no DOF in effect set {self.effects!r}")
        for nodes, vals in sc.point_loads:  # consistent loads of load_at: on prescribed DOFs, part of the reaction
            for node, row in zip(nodes, vals):
                for c, v in enumerate(row):
                    if v != 0.0 and (node, c) not in sc.prescribed:
                        if c not in pos:
                            raise ValueError(f"a point load (Scene.load_at) on node {node} component {c} has no "
                                             f"DOF in effect set {self.effects!r}")
                        self.f_ext[node * self.bs + pos[c]] += v

    # ------------------------------------------------------------------------------------------------------
    def dofs(self, U):
        """Nodal array (n_nodes, 4) → DOF vector (n_dofs,)."""
        return np.ascontiguousarray(U[:, self.comps]).ravel()

    def nodal(self, u, U=None):
        """DOF vector → nodal array (n_nodes, 4); inactive components are taken from ``U`` (else 0)."""
        out = np.zeros((self.n_nodes, 4)) if U is None else U.copy()
        out[:, self.comps] = u.reshape(self.n_nodes, self.bs)
        return out

    def impose(self, U, lam):
        """Copy of ``U`` with the prescribed values at load factor ``lam``."""
        u = self.dofs(self._state(U))
        u[self.fixed] = lam * self.fixed_values
        return self.nodal(u, U)

    def _state(self, U):
        """U as a C-contiguous float array, after checking its shape (n_nodes, 4)."""
        if np.shape(U) != (self.n_nodes, 4):
            raise ValueError(f"state U must have shape (n_nodes, 4) = ({self.n_nodes}, 4), got {np.shape(U)}")
        return np.ascontiguousarray(U, dtype=float)

    def _kernel(self, g, sel, U, order, Ke, Fe, En, coef=None, lin=NO_LIN, mixed=False):
        """Element kernel on the elements ``sel`` (slice or index array) of group ``g`` at state U; ``lin``,
        ``mixed``: the Gauss points' linearisations and whether the tangent is the mixed one
        (:func:`~isofin_fx.kernels.element_kernel`)."""
        element_kernel(self.scene.model.X, U, g.cells[sel], g.sign[sel], g.R[sel], g.wq[sel], g.Q[sel],
                       g.nA[sel], g.Mr[sel], g.F[sel], g.coef[sel] if coef is None else coef, g.hinge[sel],
                       self.comps, order, Ke, Fe, En, lin, mixed)

    def update_frames(self, U, threshold=0.0, reversal=None):
        """Rebase the frames of all Gauss points (straight strips have none) onto the current directors at
        the converged state U (:func:`~isofin_fx.kernels.rebase_frames`) when the tangent anywhere on a beam,
        fibre or arc has turned past ``threshold`` (cosine, :meth:`tangent_reversal`) from its frame's
        tangent.

        The smallest rotation Λ(T, t) of Bauer's frame is singular at t = −T, so a fibre folding back on
        itself would otherwise degenerate its twist parametrisation.  All points move together: patches
        sharing a node share its twist DOF, which stays meaningful only while their frames at the node are
        rebased on the same state (rebasing some points alone makes the twist compensation of a rotation
        jump between points, which stiffens the junctions).  The energy at U is unchanged; afterwards the
        discrete frame field differs from the unrebased one by a rotation about t (the composition of
        smallest rotations is path dependent), an O(discretisation error) change of the answers.  Spatial
        effect sets only (the planar kernel has no such singularity, other sets no twist); ``threshold=None``
        does nothing.  ``reversal``: :meth:`tangent_reversal` of U if already known.  Returns the number of
        rebased Gauss points.
        """
        if threshold is not None and not (-1 < threshold <= 1):
            raise ValueError(f"threshold must be None or a cosine in (-1, 1], got {threshold}")
        if threshold is None or self.dof_set != "spatial":
            return 0
        if (self.tangent_reversal(U) if reversal is None else reversal)[0] >= threshold:
            return 0
        U = self._state(U)
        x = self.scene.model.X + U[:, :3]
        count, before = 0, [(g.Q.copy(), g.F.copy()) for g in self.groups]
        for g in self.groups:
            done = np.empty(len(g.cells), dtype=np.int64)
            rebase_frames(self.scene.model.X, U, g.cells, g.sign, g.R, g.hinge, g.Q, g.F, np.inf, done)
            if np.any(done < 0):  # all frames as they were, then the error
                for h, (Q, F) in zip(self.groups, before):
                    h.Q[:], h.F[:] = Q, F
                raise FloatingPointError(f"a tangent of patch {int(g.patch[np.argmax(done < 0)])} reversed exactly "
                                         f"(t = -T) within one step: the frame cannot be rebased; use smaller "
                                         f"load steps")
            count += int(done.sum())
        for term in self.couples + self.joints:  # the end frames of rotation terms move with the kernel's
            for fr in term.frames():
                fr.rebase(x[fr.nodes], U[fr.nodes, 3])
        self.timings["rebased"] += count
        for lin in self._lin:  # the linearisations are in the old frames' coordinates
            lin[..., LIN - 1] = 0.0
        return count

    def evaluate(self, U, lam, order=2, mixed=False):
        """Energies, residual and (order 2) tangent at state ``U`` and load factor ``lam``.

        ``mixed``: the tangent is the mixed-integration-point one (spatial kernel only): the Hessian with
        the stresses of the strains linearised at the last state evaluated with a residual
        (:func:`~isofin_fx.kernels.point_energy`; Magisano et al. 2017), which tends to the Hessian as the
        iterates converge.  Energies and residual are the same either way; its inertia is not the Hessian's.

        Returns a dict: ``energy`` (internal, by role and term: (len(ROLES), 3) array), ``external``
        (potential of the loads), ``f_int`` (n_dofs,), ``residual`` = f_int − f_ext(λ) + moment terms,
        ``f_abs`` (sum of absolute element contributions: a round-off scale), ``load_norm`` (‖loads at λ‖₂), and, for order 2, the tangent
        assembled into ``self.A`` (constraints not yet applied); ``mixed``: whether that tangent is the mixed one.
        """
        self._check_open()
        t_start = time.perf_counter()
        t_kernel = 0.0
        X = self.scene.model.X
        U = self._state(U)
        if not np.all(np.isfinite(U)):
            raise FloatingPointError("state contains NaN or inf")
        f_int = np.zeros(self.n_dofs)
        f_abs = np.zeros(self.n_dofs)
        energy = np.zeros((len(ROLES), 3))
        if order >= 2:
            self.A.zeroEntries()
        for k, (g, buf) in enumerate(zip(self.groups, self._buffers)):
            lo, hi = self.layout.element_ranges[k]
            sl = slice(lo, hi)
            Ke, Fe, En = buf["Ke"], buf["Fe"], buf["En"]
            t0 = time.perf_counter()
            self._kernel(g, sl, U, order, Ke, Fe, En, lin=self._lin[k], mixed=mixed)
            t_kernel += time.perf_counter() - t0
            for term in range(3):
                energy[:, term] += np.bincount(g.role[sl], En[:, term], len(ROLES))
            if order >= 1:
                assembly.add_element_forces(f_int, f_abs, g.cells[sl], Fe)
            if order >= 2 and self._csr:
                assembly.add_element_matrices_csr(self._csr, k, Ke)
            elif order >= 2:
                assembly.add_element_matrices(self.A, self.layout.cells[k], Ke)
        f_couples = self._rotation_terms(U, lam, order, f_int, f_abs, energy)
        if self.comm.size > 1:
            energy = self.comm.allreduce(energy)
            if order >= 1:
                f_int = self.comm.allreduce(f_int)
                f_abs = self.comm.allreduce(f_abs)
        out = dict(energy=energy, mixed=bool(mixed and order >= 2 and self.dof_set == "spatial"))
        ext = -lam * (self.f_ext @ self.dofs(U))
        if order >= 1:
            loads = self.f_ext + f_couples  # per unit λ, at U
            out.update(f_int=f_int, f_abs=f_abs, residual=f_int - lam * loads)
            f_load = -lam * loads
        moment_blocks = []
        for mo in self.scene.moments:
            th, g_, H_ = _chord_angle(X, U, mo)
            ext -= lam * mo.M * th
            if order >= 1:
                for node, sgn in ((mo.end, 1.0), (mo.prev, -1.0)):
                    for c in range(3):
                        if c in self.comps:
                            k = node * self.bs + list(self.comps).index(c)
                            out["residual"][k] -= lam * mo.M * sgn * g_[c]
                            f_load[k] -= lam * mo.M * sgn * g_[c]
                            loads[k] += mo.M * sgn * g_[c]
            if order >= 2:
                moment_blocks.append(-lam * mo.M * H_)
        out["external"] = ext
        if order >= 1:
            out["load_norm"] = np.linalg.norm(f_load)
            out["loads"] = loads
        if order >= 2:
            for i, H_ in enumerate(moment_blocks):
                self._add_moment_tangent(i, H_)
            assembly.finish_matrix(self.A)
            self._bc_applied = self._factored = False
            self._unshifted = None  # diagonal saved by shift_scale()
        self.timings["kernel"] += t_kernel
        self.timings["evaluations"] += 1
        self.timings["assembly"] += time.perf_counter() - t_start - t_kernel
        return out

    def linear_forces(self, u):
        """Internal forces K₀ u (n_dofs,) and energies of the linear model about the reference state.

        K₀ is the tangent at U = 0 (no load stiffness).  It is linear in the section stiffnesses, so the
        part of one energy term is the element tangent with only that term's coefficients (membrane EA;
        bending E I3, E I2; torsion G Ip): the energies ½ d_eᵀ K₀,e d_e come by role and term as a
        (len(ROLES), 3) array.  ``u`` : (n_dofs,) DOF vector.  Overwrites the element buffers (one kernel
        pass per present term), not the assembled tangent.  Returns (f_int, energy).
        """
        if self.timings["rebased"]:
            raise RuntimeError("linear_forces needs the reference frames, but this problem's frames were rebased "
                               "by a nonlinear run (NewtonOptions.rebase): use a fresh Problem")
        U0 = np.zeros((self.n_nodes, 4))
        f_int = np.zeros(self.n_dofs)
        energy = np.zeros((len(ROLES), 3))
        for k, (g, buf) in enumerate(zip(self.groups, self._buffers)):
            lo, hi = self.layout.element_ranges[k]
            sl = slice(lo, hi)
            Ke, Fe, En = buf["Ke"], buf["Fe"], buf["En"]
            idx = (g.cells[sl, :, None] * self.bs + np.arange(self.bs)).reshape(hi - lo,
                                                                                self.bs * g.cells.shape[1])
            de = u[idx]
            for term, cols in enumerate(((0,), (1, 2), (3,))):
                coef = np.zeros_like(g.coef[sl])
                coef[:, cols] = g.coef[sl][:, cols]
                if not coef.any():
                    continue
                self._kernel(g, sl, U0, 2, Ke, Fe, En, coef=coef)
                fe = np.einsum("eij,ej->ei", Ke, de)
                f_int += np.bincount(idx.ravel(), fe.ravel(), self.n_dofs)
                np.add.at(energy[:, term], g.role[sl], 0.5 * np.einsum("ei,ei->e", de, fe))
        X = self.scene.model.X
        for t, _ in self._internal_terms():  # rigid joints and direction holds: their Hessian at the reference
            rows, dofs = self._local_dofs(t.nodes)
            K = complex_jacobian(t.forces, X[t.nodes], np.zeros(len(t.nodes)))[np.ix_(rows, rows)]
            ft = K @ u[dofs]
            np.add.at(f_int, dofs, ft)
            energy[ROLES.index("strip"), 1] += 0.5 * u[dofs] @ ft
        if self.comm.size > 1:
            f_int = self.comm.allreduce(f_int)
            energy = self.comm.allreduce(energy)
        return f_int, energy

    def _block_ranks(self, node_sets):
        """(len(node_sets),) rank that adds each end moment's tangent block: the lowest rank holding all of its
        nodes (the rank of the patch's end element always does)."""
        g2l = self.layout.global_to_local
        mine = np.array([self.comm.rank if np.all(g2l[np.asarray(ns)] >= 0) else self.comm.size
                         for ns in node_sets], dtype=np.int64)
        out = np.empty_like(mine)
        self.comm.Allreduce(mine, out, op=MPI.MIN)
        return out

    def _add_moment_tangent(self, i, H):
        """Add H (3×3, w.r.t. the chord) for the node pair (prev, end) of moment i: [[H, −H], [−H, H]] on
        translations (on one rank; PETSc sends ghost rows to their owners)."""
        if self.comm.rank != self._moment_rank[i]:
            return
        mo = self.scene.moments[i]
        pos = [list(self.comps).index(c) for c in range(3) if c in self.comps]
        comp3 = [c for c in range(3) if c in self.comps]
        Hb = H[np.ix_(comp3, comp3)]
        Ke = np.zeros((1, 2 * self.bs, 2 * self.bs))
        for a, sa in ((0, -1.0), (1, 1.0)):
            for b, sb in ((0, -1.0), (1, 1.0)):
                Ke[0][np.ix_([a * self.bs + p for p in pos], [b * self.bs + p for p in pos])] = sa * sb * Hb
        cells = self.layout.global_to_local[np.array([[mo.prev, mo.end]])].astype(np.int32)
        assembly.add_element_matrices(self.A, cells, Ke)

    # ------------------------------------------------------------------------------------------------------
    def factorise(self, inertia=True):
        """Factorise the tangent held (constraints applied first, symmetrically) unless already factorised,
        and return its inertia on the free DOFs: (negative, zero) pivot counts of the LDLᵀ factorisation
        (Sylvester's law of inertia: the numbers of negative and zero eigenvalues of the tangent restricted to
        the free DOFs; the constrained rows carry a unit diagonal).  The tangent is the energy's Hessian
        (plus any shift, :meth:`shift`): no negative pivot at an equilibrium means a stable one.  Raises
        FloatingPointError if the factorisation fails.

        A problem with non-conservative end moments (``symmetric`` False: 3-D dead or follower couples) has an
        unsymmetric tangent, factorised by LU, which has no inertia: ``inertia=False`` factorises it (and
        returns None); asking for the inertia raises ValueError — such a problem has no potential energy to
        minimise, so :func:`~isofin_fx.solvers.solve` does not apply to it; :func:`~isofin_fx.solvers.arc_length`
        (with ``lam_max``) does."""
        self._check_open()
        if inertia and not self.symmetric:
            raise ValueError("the scene has non-conservative end moments (Scene.dead_moment / follower_moment): "
                             "no potential energy to minimise and no inertia of its unsymmetric tangent; "
                             "trace it with solvers.arc_length(..., lam_max=λ_end), which lands on λ_end, or "
                             "step it by Newton's iteration, solve(..., options=NewtonOptions(stable=False))")
        if not self._factored:
            t0 = time.perf_counter()
            if not self._bc_applied:
                if self._csr:
                    assembly.apply_dirichlet_csr(self._csr, self._fixed_rows())
                else:
                    assembly.apply_dirichlet(self.A, None, self._fixed_local())
                self._bc_applied = True
            self.ksp.setOperators(self.A)
            try:
                self.ksp.setUp()  # the factorisation
            except PETSc.Error as err:
                raise FloatingPointError(f"factorisation of the tangent failed ({err}); the tangent is probably "
                                         "singular: check that every rigid-body mode is supported") from err
            if self.symmetric:
                neg, zero, _ = self.ksp.getPC().getFactorMatrix().getInertia()
                self._inertia = (int(neg), int(zero))
            else:
                self._inertia = None
            self._factored = True
            dt = time.perf_counter() - t0
            self.timings["factor"] += dt
            self.timings["solve"] += dt
            self.timings["factorisations"] += 1
        return self._inertia

    def solve_linear(self, rhs):
        """Solve A du = rhs on the free DOFs (du = 0 on constrained DOFs); A must hold the tangent.

        Constraints are applied symmetrically (rows and columns zeroed, unit diagonal) and the tangent is
        factorised (:meth:`factorise`) once per tangent, so that several right-hand sides share it.
        Returns du (n_dofs,) on every rank.
        """
        self.factorise(inertia=False)
        t0 = time.perf_counter()
        r = rhs.copy()
        r[self.fixed] = 0.0
        assembly.from_global_array(self.layout, r, self.b)
        self.ksp.solve(self.b, self.x)
        reason = self.ksp.getConvergedReason()
        if reason < 0:
            raise FloatingPointError(f"linear solver failed (PETSc KSP reason {reason}); the tangent is "
                                     "probably singular: check that every rigid-body mode is supported")
        du = assembly.to_global_array(self.layout, self.x)
        if not np.all(np.isfinite(du)):
            raise FloatingPointError("linear solve returned NaN/inf: singular tangent (unsupported structure?)")
        du[self.fixed] = 0.0
        self.timings["solve"] += time.perf_counter() - t0
        self.timings["solves"] += 1
        return du

    def close(self):
        """Free the PETSc objects (tangent, vectors, MUMPS factors) now; collective.  The Problem cannot
        evaluate or solve afterwards."""
        if self._finalizer is not None:
            self._finalizer()  # (runs once)
        else:
            _destroy(self._petsc)
        self.closed = True

    def _check_open(self):
        if self.closed:
            raise RuntimeError("the Problem is closed (its PETSc objects are freed)")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def shift_scale(self):
        """The scale S of :meth:`shift` (n_dofs,), global DOF order, zero on constrained DOFs: each free DOF's
        own stiffness |K_ii|, floored at _SHIFT_FLOOR × the median |K_ii| of its field (one median for the
        translations, one for the twist), from the tangent held (that of the last order-2 :meth:`evaluate`;
        its unshifted diagonal is saved on the first call).

        A diagonal scaling (Marquardt 1963; Moré 1978, §4): the junction arcs and strips are ~1e10 times
        stiffer than fibre bending, so a shift of one stiffness for every DOF either leaves a negative
        curvature of a stiff junction uncorrected or, large enough to correct it, freezes the soft fibres;
        scaled per DOF, δ is the shift relative to each DOF's own stiffness.  The floor keeps DOFs of near-zero
        stiffness (a twist without torsion) in the shift."""
        self._check_open()
        if not hasattr(self, "_bc_applied"):
            raise RuntimeError("shift needs the tangent of an order-2 evaluate()")
        if self._unshifted is None:  # (the constraints leave the free DOFs' diagonal as assembled)
            self._unshifted = assembly.get_diagonal(self.A, self._diagonal)
            self._diagonal.array[:] = self._unshifted
            d = np.abs(assembly.to_global_array(self.layout, self._diagonal)).reshape(self.n_nodes, self.bs)
            free = np.zeros(self.n_dofs, bool)
            free[self.free] = True
            free = free.reshape(self.n_nodes, self.bs)
            med = np.array([np.median(d[free[:, c], c]) if free[:, c].any() else 0.0 for c in range(self.bs)])
            tr = [i for i, c in enumerate(self.comps) if c < 3]
            med[tr] = np.median(d[:, tr][free[:, tr]]) if free[:, tr].any() else 0.0
            self._scale = np.where(free, np.maximum(d, _SHIFT_FLOOR * med[None, :]), 0.0).ravel()
            self._scale_local = self._scale.reshape(self.n_nodes, self.bs)[self.layout.local_to_global[
                :self.layout.n_owned]].ravel()
        return self._scale

    def shift(self, delta):
        """Shift the tangent held (that of the last order-2 :meth:`evaluate`): A ← K + δ S on the free DOFs,
        S = diag(s) of :meth:`shift_scale` (each DOF's own stiffness: δ is dimensionless).  Positive definite
        for a large enough δ where K is not (the inertia correction of :func:`~isofin_fx.solvers.minimise`).

        It may be called again after :meth:`solve_linear` with another δ: the diagonal is then set from the
        unshifted one saved at the first call, the constraints stay applied (unit diagonal), and the next
        solve refactorises — the same matrix as re-evaluating and shifting, at the cost of a factorisation
        only.  Returns S."""
        self._check_open()
        if not (np.isfinite(delta) and delta >= 0):
            raise ValueError(f"shift delta must be a finite number >= 0, got {delta!r}")
        S = self.shift_scale()
        unit = self._fixed_local() if self._bc_applied else ()
        assembly.shift_diagonal(self.A, self._unshifted, delta * self._scale_local, self._diagonal, unit)
        self._factored = False
        return S

    def tangent_times(self, v):
        """A v (n_dofs,) for a DOF vector v (n_dofs,), with A the tangent of the last order-2
        :meth:`evaluate` before constraints are applied (so call it before :meth:`solve_linear`)."""
        if getattr(self, "_bc_applied", True):
            raise RuntimeError("tangent_times needs the tangent of an order-2 evaluate() not yet used by "
                               "solve_linear() (which applies the constraints to it)")
        assembly.from_global_array(self.layout, v, self.b)
        self.A.mult(self.b, self.x)
        return assembly.to_global_array(self.layout, self.x)

    def _fixed_local(self):
        if not hasattr(self, "_fixed_loc"):
            node, comp = np.divmod(self.fixed, self.bs)
            loc = self.layout.global_to_local[node]
            owned = (loc >= 0) & (loc < self.layout.n_owned)
            self._fixed_loc = (loc[owned] * self.bs + comp[owned]).astype(np.int32)
        return self._fixed_loc

    def _fixed_rows(self):
        """(n_local_rows,) bool: the constrained rows of the tangent (:meth:`_fixed_local` as a mask)."""
        if not hasattr(self, "_fixed_mask"):
            self._fixed_mask = np.zeros(self.layout.n_owned * self.bs, dtype=bool)
            self._fixed_mask[self._fixed_local()] = True
        return self._fixed_mask

    def free_rigid_modes(self):
        """Rigid-body modes that no support restrains, per connected piece of the model, as readable names.

        For each piece (nodes connected through elements) the linearised rigid motions — translations and
        rotations ω × (X − c) about the centre c of the piece's supported nodes (with the twist ω·d at each node) available in the effect set — are restricted to
        the constrained DOFs; a null space there is a free mode, which would make the tangent singular.
        Returns a list of strings such as ``"piece 0 (nodes 0-23): rotation about z"`` (empty: supported).
        """
        import scipy.linalg
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        cells = self._cell_groups()
        r = np.concatenate([np.repeat(c[:, :1], c.shape[1], axis=1).ravel() for c in cells])
        c_ = np.concatenate([c.ravel() for c in cells])
        n_pieces, label = connected_components(coo_matrix((np.ones(len(r)), (r, c_)),
                                                          shape=(self.n_nodes,) * 2), directed=False)
        X, D = self.scene.model.X, self.scene.model.directions
        fixed = np.zeros(self.n_dofs, bool)
        fixed[self.fixed] = True
        planar = self.dof_set == "planar"
        names = ["translation along x", "translation along y"] + ([] if planar else ["translation along z"])
        axes = [np.array([0.0, 0, 1])] if planar else list(np.eye(3))
        names += [f"rotation about {'xyz'[np.argmax(a)]}" for a in axes]
        out = []
        for k in range(n_pieces):
            nodes = np.flatnonzero(label == k)
            held = nodes[fixed.reshape(self.n_nodes, self.bs)[nodes].any(axis=1)]
            ctr = X[held if len(held) else nodes].mean(axis=0)  # rotations about the supports' centre
            modes = []
            for i in range(len(names) - len(axes)):
                U = np.zeros((self.n_nodes, 4))
                U[nodes, i] = 1.0
                modes.append(self.dofs(U))
            for a in axes:
                U = np.zeros((self.n_nodes, 4))
                U[nodes, :3] = np.cross(a, X[nodes] - ctr)
                U[nodes, 3] = D[nodes] @ a
                modes.append(self.dofs(U))
            Mf = np.array(modes).T
            # modes that do not exist in this DOF set (a rotation about a straight fibre's own axis without a
            # twist DOF) drop out: work in an orthonormal basis of the modes' span
            Ub, sb, _ = np.linalg.svd(Mf, full_matrices=False)
            basis = Ub[:, sb > 1e-10 * sb.max()]
            R = np.vstack([basis[fixed], self._hold_rows() @ basis])
            if R.shape[0] == 0:
                null = np.eye(basis.shape[1])
            else:
                sv, vt = np.linalg.svd(R, full_matrices=True)[1:]
                sv = np.r_[sv, np.zeros(basis.shape[1] - len(sv))]
                null = vt[sv <= 1e-10]
            coeff = np.linalg.lstsq(Mf, basis @ null.T, rcond=None)[0].T  # in terms of the named modes
            # the named modes that span the null space, whichever basis of it the SVD returned (which differs
            # between LAPACK builds): pivoted QR takes len(null) independent ones, the largest first
            free = sorted(int(i) for i in scipy.linalg.qr(coeff, mode="r", pivoting=True)[1][:len(coeff)]) \
                if len(coeff) else []
            if free:
                out.append(f"piece {k} (nodes {nodes.min()}-{nodes.max()}, {len(nodes)} nodes): "
                           + ", ".join(names[i] for i in free))
        return out

    def _hold_rows(self):
        """(2 per hold, n_dofs) the constraints the direction holds of oblique free-stretch clamps add to the
        supports: the neighbour node's translations normal to the held tangent."""
        rows = []
        for h in self.holds:
            nb = h.nodes[1 - h.frame.end]
            for n in (h.frame.A2, h.frame.A3):
                r = np.zeros((self.n_nodes, 4))
                r[nb, :3] = n
                rows.append(self.dofs(r))
        return np.array(rows).reshape(-1, self.n_dofs)

    def check_supported(self):
        """Raise ValueError naming the free rigid-body modes, if any (see :meth:`free_rigid_modes`)."""
        free = self.free_rigid_modes()
        if free:
            raise ValueError("unsupported structure, the tangent would be singular; free rigid-body modes: "
                             + "; ".join(free[:5]) + (f" (and {len(free) - 5} more pieces)" if len(free) > 5 else ""))

    def reactions(self, f_int, nodes):
        """Sum of the internal forces over ``nodes``: (4,) (x, y, z, twist torque; 0 where not a DOF)."""
        F = np.zeros(4)
        F[self.comps] = f_int.reshape(self.n_nodes, self.bs)[np.asarray(nodes, dtype=np.int64)].sum(axis=0)
        return F

    def element_energies(self, U):
        """Energies of every element at state U: list per group (``self.groups``) of (n_el, 3) arrays
        (membrane, bending, torsion), in the group's element order."""
        U = np.ascontiguousarray(U, dtype=float)
        out = []
        for g in self.groups:
            En = np.zeros((len(g.cells), 3))
            self._kernel(g, slice(None), U, 0, np.zeros((1, 1, 1)), np.zeros((1, 1)), En)
            out.append(En)
        return out

    def patch_forces(self, U, patches):
        """Internal forces (n_nodes, 4) of the elements of ``patches`` only at state U, summed over them
        (zeros on components that are not DOFs)."""
        patches = np.asarray(sorted(set(int(p) for p in patches)), dtype=np.int64)
        U = np.ascontiguousarray(U, dtype=float)
        out = np.zeros((self.n_nodes, self.bs))
        for g in self.groups:
            sel = np.flatnonzero(np.isin(g.patch, patches))
            if len(sel) == 0:
                continue
            nen = g.cells.shape[1]
            Fe = np.zeros((len(sel), self.bs * nen))
            self._kernel(g, sel, U, 1, np.zeros((1, 1, 1)), Fe, np.zeros((len(sel), 3)))
            np.add.at(out, g.cells[sel], Fe.reshape(len(sel), nen, self.bs))
        full = np.zeros((self.n_nodes, 4))
        full[:, self.comps] = out
        return full

    def min_stretch(self, U):
        """Smallest centreline stretch |x'|/|A1| over the Gauss points of the beam, fibre and arc patches at
        state U, and the patch where it occurs: (stretch, patch); (inf, -1) without such patches.

        The beam's kinematics need a regular centreline (x' ≠ 0: Bauer's frame is built on t = x'/|x'|, its
        curvatures carry 1/|x'|³).  Its Green–Lagrange membrane energy does not keep it regular: the energy
        stays finite, EA/8 per unit length, as an element is squeezed to a point (the axial force vanishes
        there), so the total energy can fall along paths that collapse an element (the minimiser's
        admissible set, :func:`~isofin_fx.solvers.minimise`).  ValueError for a state with NaN or inf.
        """
        return self._centreline_extremes(U)[0]

    def tangent_reversal(self, U):
        """Smallest cosine T·t between the frame's and the current tangent over all Gauss points of the
        beam, fibre and arc patches at state U, and the patch where it occurs: (cos, patch).

        The frame of Bauer's beam (formulation §1.2–1.4) is the smallest rotation of the reference frame
        from T to t, which is singular at t = −T.  As the cosine approaches −1 (a fibre folding back on
        itself, e.g. a loop at a gripped end) the twist parametrisation degenerates and Newton stalls or
        oscillates; :meth:`update_frames` rebases such points (T is then the rebased frame's tangent).
        ValueError for a state with NaN or inf.
        """
        return self._centreline_extremes(U)[1]

    def _centreline_extremes(self, U):
        """((smallest stretch, patch), (smallest cosine T·t, patch)) over the Gauss points of the beam, fibre
        and arc patches at U (:func:`~isofin_fx.kernels.centreline_extremes`); (inf, -1) without them.
        ValueError for a state with NaN or inf (its tangents have no direction)."""
        U = self._state(U)
        if not np.all(np.isfinite(U[:, :3])):
            raise ValueError("the state contains NaN or inf: no centreline stretch or tangent direction")
        out = [(np.inf, -1), (np.inf, -1)]
        for g in self.groups:
            lo, co = np.empty(len(g.cells)), np.empty(len(g.cells))
            centreline_extremes(self.scene.model.X, U, g.cells, g.R, g.Q, g.nA, g.role == ROLES.index("strip"), lo, co)
            for k, v in enumerate((lo, co)):
                e = int(np.argmin(v))
                if v[e] < out[k][0]:
                    out[k] = (float(v[e]), int(g.patch[e]))
        return out

    def strip_kink(self, U):
        """Largest kink θ [rad] between the two legs of a straight bending strip at state U, and its patch:
        (θ, patch); (0.0, -1) without straight strips.

        A strip stands for G¹ continuity at a joint; θ is what it lets through (its compliance, M/k_strip at
        small kinks).  A kink beyond ~π/2 means the strip no longer holds the joint: a junction folded back
        (its energy, :func:`~isofin_fx.kernels.hinge_energy`, then grows steeply toward π).
        """
        x = self.scene.model.X + self._state(U)[:, :3]
        worst, where = 0.0, -1
        for g in self.groups:
            if not g.hinge.any():
                continue
            xe = x[g.cells[g.hinge]]
            a, b = xe[:, 1] - xe[:, 0], xe[:, 2] - xe[:, 1]
            th = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
            e = int(np.argmax(th))
            if th[e] > worst:
                worst, where = float(th[e]), int(g.patch[g.hinge][e])
        return worst, where

    def energy_by_role(self, energy):
        """{role: {"membrane", "bending", "torsion"}} from the (len(ROLES), 3) array of :meth:`evaluate`."""
        return {r: dict(zip(("membrane", "bending", "torsion"), energy[i].tolist())) for i, r in enumerate(ROLES)}


def _destroy(objs):
    """Destroy petsc4py objects (KSP first: it holds the factors and a reference to the matrix)."""
    for o in objs:
        o.destroy()


def _direct_solver(comm, A, prefix, symmetric=True, factor="mumps"):
    opts = PETSc.Options()
    defaults = {"mat_mumps_icntl_14": 100,  # MUMPS workspace margin in % of its estimate (MUMPS's default 20):
                # on 2 ranks a 242k-DOF network overflowed it (INFOG(1) = -9, numerical pivoting needs more)
                "mat_mumps_icntl_24": 1,  # null-pivot detection: PETSc's MatGetInertia for MUMPS requires it
                "mat_mumps_icntl_13": 1,  # the root front factorised without ScaLAPACK: the inertia of
                # the whole matrix, also in parallel
                "mat_mumps_cntl_1": 1e-3}  # the threshold of the numerical pivoting, 1e-3 instead of
    # MUMPS's 1e-2: at 1e-2 a 242k-DOF network's tangent (scaled by MUMPS) delayed ~14 000 pivots and took
    # 2.5x the flops; at 1e-3 ~750, the same inertia and backward errors (docs/performance.md)
    for key, value in defaults.items():
        if not opts.hasName(prefix + key):
            opts.setValue(prefix + key, value)
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("cholesky" if symmetric else "lu")
    pc.setFactorSolverType(factor)
    if factor == "petsc":
        pc.setFactorOrdering("qmd")
    ksp.setOperators(A)
    ksp.setFromOptions()
    return ksp


def _chord_angle(X, U, mo):
    """Angle of the end chord about ``mo.axis`` (radians, unwrapped by the caller's history), its gradient
    w.r.t. the chord c = x_end − x_prev (3,) and Hessian (3, 3)."""
    e = mo.axis
    c = (X[mo.end] + U[mo.end, :3]) - (X[mo.prev] + U[mo.prev, :3])
    b1 = X[mo.end] - X[mo.prev]
    b1 = b1 - (b1 @ e) * e
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(e, b1)
    c1, c2 = c @ b1, c @ b2
    r2 = c1 * c1 + c2 * c2
    th = np.arctan2(c2, c1)
    if mo.angle is not None:  # unwrap against the last evaluated angle
        th += 2 * np.pi * np.round((mo.angle - th) / (2 * np.pi))
    mo.angle = th
    g = (-c2 * b1 + c1 * b2) / r2
    h11, h22, h12 = 2 * c1 * c2 / r2**2, -2 * c1 * c2 / r2**2, (c2 * c2 - c1 * c1) / r2**2
    H = h11 * np.outer(b1, b1) + h22 * np.outer(b2, b2) + h12 * (np.outer(b1, b2) + np.outer(b2, b1))
    return th, g, H
