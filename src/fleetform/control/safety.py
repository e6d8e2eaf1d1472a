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
        if not self.horizon > self.height:
            raise ParameterError(
                f"safety.horizon: pairs farther apart than the horizon are left out of the filter and of its "
                f"check, so it must exceed the protected region's half-height safety.height = {self.height:g} m, "
                f"got {self.horizon!r}"
            )

    @property
    def closing_speed_max(self) -> float:
        """The closing speed (m/s) up to which a pair that enters the horizon is kept outside its
        region: B̈ + k1Ḃ + k0B ≥ 0 keeps B ≥ 0 from ψ = Ḃ + pB ≥ 0 (p the slower real pole,
        k1 = p + p', k0 = pp'), and a pair at distance D closing at v along a semi-axis ℓ of the
        region has ψ ≥ 0 while v ≤ p (D − ℓ²/D)/2; at D = horizon with ℓ = height (the worst
        direction). NaN for complex poles (k1² < 4k0), where this bound does not apply."""
        disc = self.k1 * self.k1 - 4.0 * self.k0
        if disc < 0.0:
            return float("nan")
        p = 0.5 * (self.k1 - np.sqrt(disc))
        return float(0.5 * p * (self.horizon - self.height**2 / self.horizon))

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


#: rounds of cutting planes for the thrust bound ‖û'_i‖ ≤ ū_i (each adds a plane at every agent
#: outside it; the point of the last round is checked as well)
CUT_ROUNDS = 10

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


#: the rows of the QP are kept by their structure (issue 11: the dense (m, 3n) matrices made the
#: filter O(m·n) per step in Python, most of a 100-pair run): a row r has +v_r at agent I[r] and
#: −v_r at agent J[r] (a pair row, a_ijᵀ(û_i − û_j)), or only +v_r at I[r] with J[r] = −1 (a thrust
#: cut n_iᵀû_i). The products below are those of the dense G with its zero columns left out.


def rows_apply(I, J, V, x):
    """G x (m,) for the rows (I, J, V) (I, J (m,) agent indices, J < 0: none; V (m, 3)) and the
    stacked inputs x (n, 3)."""
    out = np.einsum("ma,ma->m", V, x[I])
    two = J >= 0
    out[two] -= np.einsum("ma,ma->m", V[two], x[J[two]])
    return out


def rows_transpose(I, J, V, lam, n):
    """Gᵀλ as (n, 3) for the rows (I, J, V) and multipliers λ (m,)."""
    out = np.zeros((n, 3))
    lv = lam[:, None] * V
    np.add.at(out, I, lv)
    two = J >= 0
    np.add.at(out, J[two], -lv[two])
    return out


def rows_sign(I, J):
    """The signs of the agent blocks that two rows on agents (I, J) share (m, m): +1 where both
    have their + (or both their −) entry at one agent, −1 where one has its + and the other its −
    entry there, summed over the agents they share; 0 for rows on disjoint agents. It depends on
    the rows' agents only, so one set of rows computes it once for all its products."""
    two = J >= 0
    C = (I[:, None] == I[None, :]).astype(float)
    C -= (I[:, None] == J[None, :]) & two[None, :]
    C -= (J[:, None] == I[None, :]) & two[:, None]
    C += (J[:, None] == J[None, :]) & two[:, None] & two[None, :]
    return C


def rows_gram(I, J, V, H, C=None):
    """G Hᵀ (m, m) for two row sets on the same agents (rows ±V and ±H at I, J): the 3-vector
    products V_p·H_q times their :func:`rows_sign` (C: that matrix, if the caller has it)."""
    if C is None:
        C = rows_sign(I, J)
    return C * np.einsum("pa,qa->pq", V, H)


def rows_matrix(I, J, V, n):
    """The rows as a scipy CSC matrix (m, 3n), explicit zeros left out (the QP's constraint
    matrix: the same entries in the same order as from the dense rows). Built from its CSC arrays
    directly: the entries sorted by column, then row (no two share both: a row's agents differ)."""
    import scipy.sparse as sp  # on use: scenarios import this module, `check` needs no scipy

    m = I.size
    two = J >= 0
    rows = np.concatenate([np.repeat(np.arange(m), 3), np.repeat(np.arange(m)[two], 3)])
    cols = np.concatenate(
        [(3 * I[:, None] + np.arange(3)).ravel(), (3 * J[two][:, None] + np.arange(3)).ravel()]
    )
    vals = np.concatenate([V.ravel(), -V[two].ravel()])
    nz = vals != 0.0
    rows, cols, vals = rows[nz], cols[nz], vals[nz]
    order = np.lexsort((rows, cols))
    indptr = np.zeros(3 * n + 1, dtype=np.int64)
    np.cumsum(np.bincount(cols, minlength=3 * n), out=indptr[1:])
    return sp.csc_matrix((vals[order], rows[order], indptr), shape=(m, 3 * n))


class SafetyQP:
    """The filter of one run: :meth:`solve` at order 0 fixes the active set and λ, :meth:`rate`
    gives û'^(1), û'^(2) for that active set. Arrays: û jets (n, 3) in F; ρ jets (n, 3) in I.
    The rows are kept by their structure (:func:`rows_apply` …): agents I, J and vectors V."""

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
        self._touched: set[int] = set()  # the agents with active rows at the last solve

    # --- rows of the pair constraints and their jets --------------------------------------------
    def _pair_rows(self, Rf, rho, rho_r, k, sel=slice(None)):
        """Rows a_ij (in F) and β_ij with their k-th time derivatives for the kept pairs ``sel``
        (indices into them; default all), in that order: row by row, so a pair's row is the same
        to the bit whichever other pairs are computed with it.

        Rf: (R_f, Ṙ_f, R̈_f); rho: (ρ, ρ̇, ρ̈, ρ⃛) actual; rho_r: (ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾)."""
        Q = self.Q
        c = self.cfg
        i, j = self.pi[sel], self.pj[sel]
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

    def _rows(self, a, pairs, cuts, k=0, kept=None):
        """(I, J, V) of the pair rows ``pairs`` (indices into a) with the vectors a (3 each) followed
        by the thrust cuts ``cuts`` (indices into this solve's cuts): their vectors n_i at order
        k = 0, held constant (zero derivatives) at k ≥ 1. ``kept``: the kept pairs that a's rows
        are (default: a has a row for every kept pair)."""
        at = pairs if kept is None else kept[pairs]
        I = np.concatenate([self.pi[at], self.cut_agent[cuts]])
        J = np.concatenate([self.pj[at], np.full(len(cuts), -1)])
        return I, J, np.vstack([a[pairs], self.cut_vec[cuts] * (k == 0)])

    # --- order 0: the QP ------------------------------------------------------------------------
    def solve(self, t, u, Rf, rho, rho_r):
        """û' (n, 3) at order 0; fixes the active set. Raises FilterInfeasible."""
        self.pi, self.pj = _pairs(rho[0], self.cfg.horizon)
        self._check_outside(t, rho[0])
        a, beta = self._pair_rows(Rf, rho, rho_r, 0)
        kept = np.arange(self.pi.size)
        w = beta[0]
        self.cut_agent, self.cut_vec = np.zeros(0, dtype=int), np.zeros((0, 3))
        cw = np.zeros(0)
        x, y = u, np.zeros(kept.size)
        if kept.size and np.any(rows_apply(self.pi, self.pj, a[0], u) > w):
            x, y = self._qp(u, self._rows(a[0], kept, []), w, t)
        for k in range(CUT_ROUNDS + 1):  # thrust bound by cutting planes at the violating points
            nrm = np.linalg.norm(x, axis=1)
            bad = np.nonzero(nrm > self.ubar * (1.0 + 1e-6))[0]
            if not bad.size:
                break
            if k == CUT_ROUNDS:  # the last round's point checked too: still outside the bound
                b = int(np.argmax(nrm / self.ubar))
                raise FilterInfeasible((self.names[b], self.names[b]), t,
                                       f"safety filter: the thrust bound of agent '{self.names[b]}' cannot be kept at t = "
                                       f"{t:.4g} s (‖û'‖ = {nrm[b]:.6g} > ū = {self.ubar[b]:.6g} after {CUT_ROUNDS} "
                                       "rounds of cutting planes)")  # fmt: skip
            self.cut_agent = np.concatenate([self.cut_agent, bad])
            self.cut_vec = np.vstack([self.cut_vec, x[bad] / nrm[bad, None]])
            cw = np.concatenate([cw, self.ubar[bad]])
            x, y = self._qp(u, self._rows(a[0], kept, np.arange(cw.size)), np.concatenate([w, cw]), t)
        I, J, V = self._rows(a[0], kept, np.arange(cw.size))
        wall = np.concatenate([w, cw])
        tol = 1e-6 * (1.0 + np.abs(wall))
        viol = rows_apply(I, J, V, x) - wall
        if viol.size and np.max(viol - tol) > 0.0:
            p = int(np.argmax(viol - tol))
            pair = (self.names[self.pi[p]], self.names[self.pj[p]]) if p < kept.size else None
            raise FilterInfeasible(pair, t, f"safety filter: QP infeasible at t = {t:.4g} s for the pair {pair} "
                                   f"(constraint violated by {viol[p]:.3g})")  # fmt: skip
        # active set: the rows with a positive multiplier (OSQP's dual); the returned point is the
        # exact KKT point of that set (OSQP's answer polished) when it still meets every row
        act = np.nonzero(y > self.cfg.active_tol)[0]
        lam = np.zeros(0)
        self.active = np.zeros(self.n, dtype=bool)
        if act.size:
            Ia, Ja, Va = I[act], J[act], V[act]
            lam = np.linalg.lstsq(
                rows_gram(Ia, Ja, Va, Va), rows_apply(Ia, Ja, Va, u) - wall[act], rcond=None
            )[0]
            xk = u - rows_transpose(Ia, Ja, Va, lam, self.n)
            if np.all(lam > 0.0) and np.all(rows_apply(I, J, V, xk) - wall <= tol):
                x = xk
            else:
                lam = y[act]
            nz = np.any(Va != 0.0, axis=1)  # the agents with a nonzero entry in an active row
            self.active[Ia[nz]] = True
            self.active[Ja[nz & (Ja >= 0)]] = True
        self.act_pairs = act[act < kept.size]
        self.act_cuts = act[act >= kept.size] - kept.size
        self.lam = lam
        self._index_active_sets()
        return x

    def leave_unchanged(self):
        """The state :meth:`solve` leaves when the nominal û meets every row and the thrust bound
        (it returns û itself, with no cut and no active row; :meth:`rate` then returns the nominal
        û̇, û̈): for a caller that has checked this itself (sim/filtered.py: nominal_is_clear)."""
        self.cut_agent, self.cut_vec = np.zeros(0, dtype=int), np.zeros((0, 3))
        self.active = np.zeros(self.n, dtype=bool)
        self.act_pairs = self.act_cuts = np.zeros(0, dtype=np.int64)
        self.lam = np.zeros(0)
        self._index_active_sets()

    def _index_active_sets(self):
        """Update :attr:`set_index` from the active pair rows and thrust cuts of this solve.

        A switch can leave every agent active (four active pairs becoming two), so the activity
        alone does not show it; the index does (ω_d jumps there: λ̇ is discontinuous)."""
        rows_of: dict[int, set] = {}
        for p in self.act_pairs:
            key = ("pair", int(self.pi[p]), int(self.pj[p]))
            rows_of.setdefault(int(self.pi[p]), set()).add(key)
            rows_of.setdefault(int(self.pj[p]), set()).add(key)
        for b in self.cut_agent[self.act_cuts]:
            rows_of.setdefault(int(b), set()).add(("cut", int(b)))
        for i in set(rows_of) | self._touched:  # every other agent had and has no active row
            rows = frozenset(rows_of.get(i, ()))
            if rows != self._rows_of[i]:
                self._switches[i] += 1.0
                self._rows_of[i] = rows
            self.set_index[i] = self._switches[i] if rows else 0.0
        self._touched = set(rows_of)

    def _check_outside(self, t, rho):
        """Raise FilterInfeasible if a kept pair is inside a protected region (B = dᵀQd − 1 < 0).

        A feasible QP at every step does not keep B ≥ 0 from every state: B̈ + k1Ḃ + k0B ≥ 0 keeps
        B ≥ 0 only while ψ = Ḃ + pB ≥ 0 (p a pole: k1 = p + p', k0 = pp'), and a pair that closes in
        fast enough starts with ψ < 0, its row slack (the 2ḋᵀQḋ term of β) until the pair is inside
        (:attr:`SafetyFilter.closing_speed_max`). The filter has not kept such a pair apart: the run
        stops with the pair, the time and that figure instead of flying on through the region."""
        if not self.pi.size:
            return
        d = rho[self.pi] - rho[self.pj]
        B = np.einsum("pa,ab,pb->p", d, self.Q, d) - 1.0
        p = int(np.argmin(B))
        if B[p] < 0.0:
            a, b = self.names[self.pi[p]], self.names[self.pj[p]]
            clearance = float(np.linalg.norm(d[p]) * (1.0 - 1.0 / np.sqrt(max(B[p] + 1.0, 1e-300))))
            vmax = self.cfg.closing_speed_max
            why = (
                f"it entered the horizon closing faster than the ≈ {vmax:.3g} m/s the barrier condition brakes from "
                "there (safety.closing_speed_max): raise safety.k0 and k1 or safety.horizon"
                if np.isfinite(vmax)
                else "the barrier condition with complex poles (k1² < 4 k0) did not brake it"
            )
            raise FilterInfeasible((a, b), t, f"safety filter: agents '{a}' and '{b}' are inside each other's "
                                   f"protected region at t = {t:.4g} s (clearance {clearance:.3g} m): the filter "
                                   f"did not keep the pair apart ({why})")  # fmt: skip

    def _qp(self, u, rows, ub, t):
        """OSQP on min ½‖x − u‖² s.t. G x ≤ ub for the rows (I, J, V); returns (x (n, 3), y)."""
        import osqp
        import scipy.sparse as sp  # on use: scenarios import this module, `check` needs no scipy

        x0 = u.ravel()
        m = osqp.OSQP(algebra="builtin")  # named: else each QP probes (imports) cuda and mkl first
        m.setup(P=sp.identity(x0.size, format="csc"), q=-x0, A=rows_matrix(*rows, self.n), l=np.full(ub.size, -np.inf),
                u=ub, verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=True, max_iter=200000)  # fmt: skip
        r = m.solve(raise_error=False)  # the status is read below (an infeasible QP is a diagnosis)
        status = str(r.info.status)
        if any(w in status for w in ("infeasible", "invalid", "non-convex")) or not np.all(np.isfinite(r.x)):
            # primal/dual infeasible (or inaccurate), non-convex, invalid: no usable point; a point
            # from a run out of iterations is used if it meets the rows (checked by the caller)
            # name the pair whose row the nominal input violates most (a cut row names no pair)
            K = self.pi.size
            p = int(np.argmax(rows_apply(*(r_[:K] for r_ in rows), u) - ub[:K])) if K else -1
            pair = (self.names[self.pi[p]], self.names[self.pj[p]]) if p >= 0 else None
            raise FilterInfeasible(
                pair, t, f"safety filter: QP {r.info.status} at t = {t:.4g} s, pair {pair}"
            )
        return np.asarray(r.x).reshape(self.n, 3), np.asarray(r.y)

    # --- orders 1 and 2: the KKT jets ------------------------------------------------------------
    def rate(self, order, u_jet, Rf, rho, rho_r):
        """û'^(order) (n, 3) for the active set fixed by :meth:`solve` (order 1 or 2).

        u_jet: (û, û̇[, û̈]) (n, 3) each; rho: actual (ρ, ρ̇, ρ̈[, ρ⃛])."""
        if not self.lam.size:
            return u_jet[order]
        ap, ac = self.act_pairs, self.act_cuts
        a, beta = self._pair_rows(Rf, rho, rho_r, order, ap)  # the active pairs' rows only
        mine = np.arange(ap.size)
        rows = [self._rows(ak, mine, ac, k, ap) for k, ak in enumerate(a)]  # G, Ġ, G̈ (same I, J)
        I, J = rows[0][0], rows[0][1]
        V = [r[2] for r in rows]
        C = rows_sign(I, J)
        w = [np.concatenate([bk, self.ubar[self.cut_agent[ac]] * (k == 0)]) for k, bk in enumerate(beta)]
        x, lam, n = u_jet, self.lam, self.n

        def G(k, y):  # G^(k) y
            return rows_apply(I, J, V[k], y)

        def GT(k, mult):  # G^(k)ᵀ mult, (n, 3)
            return rows_transpose(I, J, V[k], mult, n)

        def GG(k, l):  # G^(k) G^(l)ᵀ
            return rows_gram(I, J, V[k], V[l], C)

        M = GG(0, 0)
        Md = GG(1, 0) + GG(0, 1)
        lam1 = np.linalg.solve(M, G(1, x[0]) + G(0, x[1]) - w[1] - Md @ lam)
        if order == 1:
            self.lam1 = lam1
            return x[1] - GT(1, lam) - GT(0, lam1)
        Mdd = GG(2, 0) + 2 * GG(1, 1) + GG(0, 2)
        lam2 = np.linalg.solve(M, G(2, x[0]) + 2 * G(1, x[1]) + G(0, x[2]) - w[2] - Mdd @ lam - 2 * Md @ lam1)
        return x[2] - GT(2, lam) - 2 * GT(1, lam1) - GT(0, lam2)
