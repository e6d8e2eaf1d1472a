"""Safety filter on the virtual inputs û of all agents (issue 13, docs/robust.md): a control barrier
function (CBF) quadratic program that keeps every pair outside a downwash-shaped region, solved with
OSQP, and the exact time derivatives of its solution for a fixed active set (from the KKT system).

Protected region of a pair (i, j), d = ρ_i − ρ_j (I): the ellipsoid dᵀQd < 1, Q = diag(1/r², 1/r², 1/c²)
with the horizontal radius r and the vertical half-height c > r, elongated along the thrust axis
at hover (e3); defaults r = 0.12 m, c = 0.30 m of the Crazyflie downwash study of Hönig, Preiss,
Kumar, Sukhatme & Ayanian, "Trajectory planning for quadrotor swarms", IEEE T-RO 34(4), 2018 (the
same 2.5 ratio as Preiss et al., "Downwash-aware trajectory planning for large quadrotor teams",
IROS 2017). Clearance of a pair (m): ‖d‖(1 − 1/√(dᵀQd)), the distance from the surface of the
region to the other agent along the line of centres; negative inside.

Barrier B = dᵀQd − 1 (relative degree 2: d̈ = r̈ − R_f(û_i − û_j), r = ρ_{i,r} − ρ_{j,r}, the model
acceleration of the sweeps), constraint B̈ + k1 Ḃ + k0 B ≥ 0, i.e. per pair

  a_ijᵀ (û_i − û_j) ≤ β_ij,   a_ij = 2R_fᵀQd,
  β_ij = 2ḋᵀQḋ + 2dᵀQr̈ + 2k1 dᵀQḋ + k0 (dᵀQd − 1).

The QP min ½Σ‖û'_i − û_i‖² s.t. these rows (all pairs within ``horizon`` of each other) and the
thrust bound ‖û'_i‖ ≤ ū_i (cutting planes n_iᵀû'_i ≤ ū_i at the violating points, at most a few
rounds). With the active rows G x ≤ w (x = stacked û'), the KKT system gives x = û − Gᵀλ,
λ = (GGᵀ)⁻¹(Gû − w), and along the closed loop with the active set fixed

  λ̇ = M⁻¹(Ġû + Gû̇ − ẇ − Ṁλ),  λ̈ = M⁻¹(G̈û + 2Ġû̇ + Gû̈ − ẅ − M̈λ − 2Ṁλ̇),  M = GGᵀ,
  ẋ = û̇ − Ġᵀλ − Gᵀλ̇,  ẍ = û̈ − G̈ᵀλ − 2Ġᵀλ̇ − Gᵀλ̈,

where Ġ, G̈, ẇ, ẅ need ḋ (state), d̈ (actual acceleration, sweep 1) and d⃛ (actual jerk, sweep 2):
the same three network-wide sweeps as the coupling laws, no algebraic loop. The cut rows n_i are
held constant over a step (their derivatives are those of the polyhedral problem solved). At an
active-set switch λ is continuous (it is 0 on the row that enters or leaves) but λ̇ jumps, so ω_d
jumps there; between switches ω_d, ω̇_d are exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError


@dataclass(frozen=True)
class SafetyFilter:
    """Configuration of the safety filter (Scenario.safety; None: off).

    radius: horizontal radius r (m) > 0 of the protected region around each agent; height: its
    vertical half-height c (m) ≥ r (downwash); k0 (1/s²), k1 (1/s): CBF gains (k1² ≥ 4k0 gives
    real poles, so B ≥ 0 is kept from a start at rest outside); horizon (m): pairs farther apart
    than this are left out of the QP; thrust_fraction: ū_i = thrust_fraction · f_r,i^min/m_i − k_i
    bounds ‖û'_i‖ (the thesis thrust condition with û' in place of û); active_tol: a multiplier
    above this marks its row active; enabled: false keeps the configuration (and the clearance
    record) but runs without the filter, for comparisons."""

    radius: float = 0.12
    height: float = 0.30
    k0: float = 1.0
    k1: float = 2.0
    horizon: float = 5.0
    thrust_fraction: float = 0.9
    active_tol: float = 1e-9
    enabled: bool = True

    def validate(self) -> None:
        for name in ("radius", "height", "k0", "k1", "horizon", "thrust_fraction", "active_tol"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ParameterError(f"safety.{name}: must be finite and > 0, got {v!r}")
        if self.height < self.radius:
            raise ParameterError(
                f"safety.height: the downwash region is elongated along the thrust axis: must be ≥ "
                f"safety.radius = {self.radius:g}, got {self.height!r}"
            )
        if self.thrust_fraction > 1.0:
            raise ParameterError(f"safety.thrust_fraction: must be ≤ 1, got {self.thrust_fraction!r}")

    @property
    def Q(self) -> np.ndarray:
        return np.diag([self.radius**-2, self.radius**-2, self.height**-2])


def pair_clearance(rho: np.ndarray, radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Smallest pairwise clearance (m) at each time and the pair (i, j) attaining it.

    rho (T, n, 3) → (clearance (T,), pairs (T, 2)); n = 1 gives +inf and (−1, −1)."""
    rho = np.asarray(rho, dtype=float)
    T, n, _ = rho.shape
    if n < 2:
        return np.full(T, np.inf), np.full((T, 2), -1)
    i, j = np.triu_indices(n, 1)
    d = rho[:, i] - rho[:, j]
    q = np.sqrt((d[..., 0] ** 2 + d[..., 1] ** 2) / radius**2 + d[..., 2] ** 2 / height**2)
    c = np.linalg.norm(d, axis=-1) * (1.0 - 1.0 / np.maximum(q, 1e-300))
    k = np.argmin(c, axis=1)
    return c[np.arange(T), k], np.stack([i[k], j[k]], axis=1)


class FilterInfeasible(RuntimeError):
    """The QP has no solution: the agents ``pair`` cannot be kept apart within the thrust bound."""

    def __init__(self, pair, t, message):
        super().__init__(message)
        self.pair = pair
        self.time = t


#: fleets above this size find the pairs within the horizon with a k-d tree (O(n log n)) instead
#: of every one of the n(n − 1)/2 pairs; both keep the same pairs in the same order
KDTREE_MIN = 32


def _pairs(rho, horizon):
    """(i, j), i < j in the order of ``np.triu_indices``: the pairs of rows of ``rho`` (n, 3)
    closer than ``horizon``. Above KDTREE_MIN agents, a k-d tree proposes the pairs within a
    slightly larger radius and the same test as the dense path decides, so the kept pairs are the
    same bit for bit."""
    n = rho.shape[0]
    if n > KDTREE_MIN:
        from scipy.spatial import cKDTree

        cand = cKDTree(rho).query_pairs(horizon * (1.0 + 1e-9), output_type="ndarray")  # (k, 2), i < j
        cand = cand[np.lexsort((cand[:, 1], cand[:, 0]))]
        i, j = cand[:, 0], cand[:, 1]
    else:
        i, j = np.triu_indices(n, 1)
    keep = np.linalg.norm(rho[i] - rho[j], axis=1) < horizon
    return i[keep], j[keep]


class SafetyQP:
    """The filter of one run: :meth:`solve` at order 0 fixes the active set and λ, :meth:`rate`
    gives û'^(1), û'^(2) for that active set. Arrays: û jets (n, 3) in F; ρ jets (n, 3) in I."""

    def __init__(self, cfg: SafetyFilter, ubar: np.ndarray, names: list[str]):
        self.cfg = cfg
        self.Q = cfg.Q
        self.ubar = np.asarray(ubar, dtype=float)
        self.names = names
        self.n = len(names)
        self.active = np.zeros(self.n, dtype=bool)
        #: per agent, the index of its active set: 0 while the filter leaves its û unchanged, else
        #: a counter raised whenever the set of active rows touching the agent changes (a switch)
        self.set_index = np.zeros(self.n)
        self._rows_of = [frozenset()] * self.n
        self._switches = np.zeros(self.n)

    # --- rows of the pair constraints and their jets --------------------------------------------
    def _pair_rows(self, Rf, rho, rho_r, k):
        """Rows a_ij (in F) and β_ij with their k-th time derivatives for the kept pairs.

        Rf: (R_f, Ṙ_f, R̈_f); rho: (ρ, ρ̇, ρ̈, ρ⃛) actual; rho_r: (ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾)."""
        Q = self.Q
        c = self.cfg
        i, j = self.pi, self.pj
        d = [r[i] - r[j] for r in rho]  # d, ḋ, d̈, d⃛
        r = [x[i] - x[j] for x in rho_r]  # r̈, r⃛, r⁽⁴⁾

        def qd(x, y):
            return np.einsum("pa,ab,pb->p", x, Q, y)

        Qd = [x @ Q for x in d]
        a = [2.0 * np.einsum("ba,pb->pa", Rf[0], Qd[0])]
        beta = [
            2 * qd(d[1], d[1]) + 2 * qd(d[0], r[0]) + 2 * c.k1 * qd(d[0], d[1]) + c.k0 * (qd(d[0], d[0]) - 1)
        ]
        if k >= 1:
            a.append(2.0 * (np.einsum("ba,pb->pa", Rf[1], Qd[0]) + np.einsum("ba,pb->pa", Rf[0], Qd[1])))
            beta.append(4 * qd(d[1], d[2]) + 2 * qd(d[1], r[0]) + 2 * qd(d[0], r[1])
                        + 2 * c.k1 * (qd(d[1], d[1]) + qd(d[0], d[2])) + 2 * c.k0 * qd(d[0], d[1]))  # fmt: skip
        if k >= 2:
            a.append(2.0 * (np.einsum("ba,pb->pa", Rf[2], Qd[0]) + 2 * np.einsum("ba,pb->pa", Rf[1], Qd[1])
                            + np.einsum("ba,pb->pa", Rf[0], Qd[2])))  # fmt: skip
            beta.append(4 * (qd(d[2], d[2]) + qd(d[1], d[3])) + 2 * qd(d[2], r[0]) + 4 * qd(d[1], r[1])
                        + 2 * qd(d[0], r[2]) + 2 * c.k1 * (3 * qd(d[1], d[2]) + qd(d[0], d[3]))
                        + 2 * c.k0 * (qd(d[1], d[1]) + qd(d[0], d[2])))  # fmt: skip
        return a, beta

    def _G(self, a, pairs=None):
        """Dense rows (m, 3n) of the pair constraints from the per-pair vectors a (m, 3) of the
        kept pairs; only the rows of ``pairs`` (indices into the kept pairs) when given."""
        pi, pj = self.pi, self.pj
        if pairs is not None:
            a, pi, pj = a[pairs], pi[pairs], pj[pairs]
        m = a.shape[0]
        G = np.zeros((m, self.n, 3))
        rows = np.arange(m)
        G[rows, pi] = a
        G[rows, pj] = -a
        return G.reshape(m, 3 * self.n)

    # --- order 0: the QP ------------------------------------------------------------------------
    def solve(self, t, u, Rf, rho, rho_r):
        """û' (n, 3) at order 0; fixes the active set. Raises FilterInfeasible."""
        self.pi, self.pj = _pairs(rho[0], self.cfg.horizon)
        self._check_outside(t, rho[0])
        a, beta = self._pair_rows(Rf, rho, rho_r, 0)
        G = self._G(a[0])
        w = beta[0]
        x0 = u.ravel()
        cuts = np.zeros((0, 3 * self.n))
        cw = np.zeros(0)
        x, y = x0, np.zeros(G.shape[0])
        if G.shape[0] and np.any(G @ x0 > w):
            x, y = self._qp(x0, G, w, cuts, cw, t)
        for _ in range(5):  # thrust bound by cutting planes at the violating points
            xi = x.reshape(self.n, 3)
            nrm = np.linalg.norm(xi, axis=1)
            bad = np.nonzero(nrm > self.ubar * (1.0 + 1e-6))[0]
            if not bad.size:
                break
            for b in bad:
                row = np.zeros(3 * self.n)
                row[3 * b : 3 * b + 3] = xi[b] / nrm[b]
                cuts = np.vstack([cuts, row])
                cw = np.append(cw, self.ubar[b])
            x, y = self._qp(x0, G, w, cuts, cw, t)
        else:
            b = int(np.argmax(np.linalg.norm(x.reshape(self.n, 3), axis=1) / self.ubar))
            raise FilterInfeasible((self.names[b], self.names[b]), t,
                                   f"safety filter: the thrust bound of agent '{self.names[b]}' cannot be kept at t = {t:.4g} s")  # fmt: skip
        Gall = np.vstack([G, cuts])
        wall = np.concatenate([w, cw])
        tol = 1e-6 * (1.0 + np.abs(wall))
        viol = Gall @ x - wall
        if viol.size and np.max(viol - tol) > 0.0:
            p = int(np.argmax(viol - tol))
            pair = (self.names[self.pi[p]], self.names[self.pj[p]]) if p < G.shape[0] else None
            raise FilterInfeasible(pair, t, f"safety filter: QP infeasible at t = {t:.4g} s for the pair {pair} "
                                   f"(constraint violated by {viol[p]:.3g})")  # fmt: skip
        # active set: the rows with a positive multiplier (OSQP's dual); the returned point is the
        # exact KKT point of that set (OSQP's answer polished) when it still meets every row
        act = np.nonzero(y > self.cfg.active_tol)[0]
        lam = np.zeros(0)
        if act.size:
            Ga = Gall[act]
            lam = np.linalg.lstsq(Ga @ Ga.T, Ga @ x0 - wall[act], rcond=None)[0]
            xk = x0 - Ga.T @ lam
            if np.all(lam > 0.0) and np.all(Gall @ xk - wall <= tol):
                x = xk
            else:
                lam = y[act]
        self.act_pairs = act[act < G.shape[0]]
        self.act_cuts = act[act >= G.shape[0]] - G.shape[0]
        self.cuts = cuts
        self.lam = lam
        self.active = np.zeros(self.n, dtype=bool)
        rows = Gall[act]
        if rows.size:
            self.active = np.abs(rows.reshape(len(act), self.n, 3)).sum(axis=(0, 2)) > 0
        self._index_active_sets()
        return x.reshape(self.n, 3)

    def _index_active_sets(self):
        """Update :attr:`set_index` from the active pair rows and thrust cuts of this solve.

        A switch can leave every agent active (four active pairs becoming two), so the activity
        alone does not show it; the index does (ω_d jumps there: λ̇ is discontinuous)."""
        rows_of = [set() for _ in range(self.n)]
        for p in self.act_pairs:
            key = ("pair", int(self.pi[p]), int(self.pj[p]))
            rows_of[self.pi[p]].add(key)
            rows_of[self.pj[p]].add(key)
        for b in self._cut_agent():
            rows_of[b].add(("cut", int(b)))
        for i in range(self.n):
            rows = frozenset(rows_of[i])
            if rows != self._rows_of[i]:
                self._switches[i] += 1.0
                self._rows_of[i] = rows
            self.set_index[i] = self._switches[i] if rows else 0.0

    def _check_outside(self, t, rho):
        """Raise FilterInfeasible if a kept pair is inside a protected region (B = dᵀQd − 1 < 0).

        A feasible QP at every step does not keep B ≥ 0 from every state: B̈ + k1Ḃ + k0B ≥ 0 keeps
        B ≥ 0 only while ψ = Ḃ + pB ≥ 0 (p a pole: k1 = p + p', k0 = pp'), and a pair that closes in
        fast enough starts with ψ < 0, its row slack (the 2ḋᵀQḋ term of β) until the pair is inside.
        Within the thrust bound the filter cannot keep such a pair apart: the run stops with the
        pair and the time instead of flying on through the region."""
        if not self.pi.size:
            return
        d = rho[self.pi] - rho[self.pj]
        B = np.einsum("pa,ab,pb->p", d, self.Q, d) - 1.0
        p = int(np.argmin(B))
        if B[p] < 0.0:
            a, b = self.names[self.pi[p]], self.names[self.pj[p]]
            clearance = float(np.linalg.norm(d[p]) * (1.0 - 1.0 / np.sqrt(max(B[p] + 1.0, 1e-300))))
            raise FilterInfeasible((a, b), t, f"safety filter: agents '{a}' and '{b}' are inside each other's "
                                   f"protected region at t = {t:.4g} s (clearance {clearance:.3g} m): the pair "
                                   "cannot be kept apart within the thrust bound (it closed in faster than the "
                                   "barrier condition can brake)")  # fmt: skip

    def _qp(self, x0, G, w, cuts, cw, t):
        import osqp
        import scipy.sparse as sp  # on use: scenarios import this module, `check` needs no scipy

        A = sp.csc_matrix(np.vstack([G, cuts]))
        ub = np.concatenate([w, cw])
        m = osqp.OSQP(algebra="builtin")  # named: else each QP probes (imports) cuda and mkl first
        m.setup(P=sp.identity(x0.size, format="csc"), q=-x0, A=A, l=np.full(ub.size, -np.inf), u=ub,
                verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=True, max_iter=200000)  # fmt: skip
        r = m.solve(raise_error=False)  # the status is read below (an infeasible QP is a diagnosis)
        status = str(r.info.status)
        if any(w in status for w in ("infeasible", "invalid", "non-convex")) or not np.all(np.isfinite(r.x)):
            # primal/dual infeasible (or inaccurate), non-convex, invalid: no usable point; a point
            # from a run out of iterations is used if it meets the rows (checked by the caller)
            # name the pair whose row the nominal input violates most (a cut row names no pair)
            p = int(np.argmax(G @ x0 - w)) if G.shape[0] else -1
            pair = (self.names[self.pi[p]], self.names[self.pj[p]]) if p >= 0 else None
            raise FilterInfeasible(
                pair, t, f"safety filter: QP {r.info.status} at t = {t:.4g} s, pair {pair}"
            )
        return np.asarray(r.x), np.asarray(r.y)

    # --- orders 1 and 2: the KKT jets ------------------------------------------------------------
    def rate(self, order, u_jet, Rf, rho, rho_r, lam_dot=None):
        """û'^(order) (n, 3) for the active set fixed by :meth:`solve` (order 1 or 2).

        u_jet: (û, û̇[, û̈]) stacked (n, 3) each; rho: actual (ρ, ρ̇, ρ̈[, ρ⃛])."""
        if not self.lam.size:
            return u_jet[order]
        a, beta = self._pair_rows(Rf, rho, rho_r, order)
        ap = self.act_pairs
        G = [np.vstack([self._G(ak, ap), self.cuts[self.act_cuts] * (k == 0)]) for k, ak in enumerate(a)]
        w = [np.concatenate([bk[ap], self.ubar[self._cut_agent()] * (k == 0)]) for k, bk in enumerate(beta)]
        x = [uk.ravel() for uk in u_jet]
        lam = self.lam
        M = G[0] @ G[0].T
        Md = G[1] @ G[0].T + G[0] @ G[1].T
        lam1 = np.linalg.solve(M, G[1] @ x[0] + G[0] @ x[1] - w[1] - Md @ lam)
        if order == 1:
            self.lam1 = lam1
            return (x[1] - G[1].T @ lam - G[0].T @ lam1).reshape(self.n, 3)
        Mdd = G[2] @ G[0].T + 2 * G[1] @ G[1].T + G[0] @ G[2].T
        lam2 = np.linalg.solve(
            M, G[2] @ x[0] + 2 * G[1] @ x[1] + G[0] @ x[2] - w[2] - Mdd @ lam - 2 * Md @ lam1
        )
        return (x[2] - G[2].T @ lam - 2 * G[1].T @ lam1 - G[0].T @ lam2).reshape(self.n, 3)

    def _cut_agent(self):
        rows = self.cuts[self.act_cuts]
        return np.array([int(np.nonzero(r)[0][0] // 3) for r in rows], dtype=int)
