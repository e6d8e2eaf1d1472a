"""The agent-SIMD path of the continuous mode (``control = "continuous"``: the controller at every
RK4 stage) for the fleets of :mod:`fleetform.sim.simd` (law ``none``, every agent the same
parameters with no option on, p = 1, constant shapes, no disturbance).

The general loop (:func:`fleetform.sim.integrate.simulate`) evaluates, per step, the controller at
t on X, then at t + dt/2 on X + (dt/2) k₁, at t + dt/2 on X + (dt/2) k₂ and at t + dt on X + dt k₃,
each followed by the rates k_s of (4.1) under that stage's (f, τ), and combines
X + (dt/6)(k₁ + 2k₂ + 2k₃ + k₄), the attitude re-projected. Here each stage is one loop over the
agents that LLVM vectorizes (:func:`stage_sweep`: the controller and the rates of one agent at
that stage's formation frame, the same inlined helpers as :func:`fleetform.sim.simd._agent_step`),
and a last loop does the combination (:func:`combine_sweep`). One function serves the four stages,
so the controller is compiled once more, not four times. Every operation is the general loop's, in
its order: X is bit-identical (tests/unit/test_simd_continuous.py).

As in the other SIMD paths, the general loop takes every recorded step and every step where any
agent would fault (a controller fault at any stage, or a non-finite state after the step): the
SIMD path stops before it. :func:`simulate` is :func:`fleetform.sim.integrate.simulate` with those
steps handed to it one at a time and the stretches between them to :func:`advance`; it is what
:func:`fleetform.sim.run.run` calls for an :func:`eligible` continuous run. The general loop does
not call this path, so it does not carry (and compile) it: it compiles on the first such run
(≈ 30–40 s, announced) or in ``fleetform compile``.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..vehicles import layout as L
from . import integrate
from .frame import frame_at, make_workspace
from .simd import (
    U1,
    U2,
    U3,
    UNX,
    _axpy19,
    _controller,
    _frame,
    _load,
    _params,
    _rates,
    _rk4_finish,
    _store,
    shape_vectors,
    uniform_fleet,
)

__all__ = ["advance", "eligible", "simulate"]


@njit
def eligible(law_code, X, P, shapes, dist):
    """True if :func:`simulate` takes a continuous run's unrecorded steps on the SIMD path: law
    ``none`` and :func:`fleetform.sim.simd.uniform_fleet` (the hold does not apply: the controller
    runs at every stage)."""
    return law_code == 0 and uniform_fleet(X, P, shapes, dist, 1, False)


@njit  # one compiled copy of the controller for the four stages; its agent loop is the one LLVM vectorizes
def stage_sweep(xin, xbase, kout, xout, pf, fr, Pt, h, n):
    """One RK4 stage of n agents: for agent i, the controller at the stage state xin_i (flat,
    n·NX) with the stage's frame ``fr`` and the rates k_i of (4.1) under its (f, τ) into ``kout``,
    and the next stage's state xbase_i + h k_i into ``xout`` (the general loop's ``X + (h) k``;
    not read after the last stage). Returns True if any agent's controller faults."""
    bad = False
    for i in range(np.uint64(0), np.uint64(n)):
        o = UNX * i
        q = U3 * i
        x = _load(xin, o)
        f, tau, diss, b = _controller(
            x[0:3], x[3:6], x[6:15], x[15:18], (pf[q], pf[q + U1], pf[q + U2]), fr, Pt
        )
        k = _rates(x, f, tau, diss, Pt)
        _store(kout, o, k)
        _store(xout, o, _axpy19(_load(xbase, o), h, k))
        bad = bad | b
    return bad


@njit
def combine_sweep(src, k1, k2, k3, k4, dst, dt, n):
    """X + (dt/6)(k₁ + 2k₂ + 2k₃ + k₄) of n agents from ``src`` into ``dst``, the attitude
    re-projected, as the general loop does. Returns True if any agent's state sum is not finite."""
    bad = False
    for i in range(np.uint64(0), np.uint64(n)):
        o = UNX * i
        y, s = _rk4_finish(_load(src, o), dt, _load(k1, o), _load(k2, o), _load(k3, o), _load(k4, o))
        _store(dst, o, y)
        bad = bad | (not np.isfinite(s))
    return bad


@njit(nogil=True)
def advance(X, Xn, P, form, pf, t0, dt, first, stop, ws, K, Xa, Xb):
    """Steps ``first`` … ``stop`` − 1 of an :func:`eligible` continuous run from t0 with the state X
    at step ``first`` (modified in place), stopping early at a step where the general loop would
    stop. Returns the step that X is at. Xn, Xa, Xb: scratch of X's shape; K: scratch of 4 n·NX
    (the stages' rates); ``pf``: :func:`fleetform.sim.simd.shape_vectors`; ``ws``: the general
    loop's workspace. The frame at t, t + 0.5 dt and t + dt (the general loop's stage times) by the
    general loop's own compiled :func:`fleetform.sim.frame.frame_at`: inlined three times it cost
    ≈ 50 s more to compile (85 s against 35 s for this path), one compiled copy of its own 18 s,
    for ≈ 20 % (inlined) or ≈ 6 % (a copy) of a step at n = 1 (docs/design.md)."""
    n = X.shape[0]
    nn = n * L.NX
    Pt = _params(P[0])
    a = X.reshape(nn)
    b = Xn.reshape(nn)
    xa = Xa.reshape(nn)
    xb = Xb.reshape(nn)
    k1, k2, k3, k4 = K[0:nn], K[nn : 2 * nn], K[2 * nn : 3 * nn], K[3 * nn : 4 * nn]
    half = 0.5 * dt
    step = first
    while step < stop:
        t = t0 + step * dt
        rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t)
        fr0 = _frame(rho_f_jet, Rf_jet, wf_jet)  # values: the next frame_at overwrites the jets
        rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t + 0.5 * dt)
        frh = _frame(rho_f_jet, Rf_jet, wf_jet)
        rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t + dt)
        fr1 = _frame(rho_f_jet, Rf_jet, wf_jet)
        src, dst = (a, b) if (step - first) % 2 == 0 else (b, a)
        bad = stage_sweep(src, src, k1, xa, pf, fr0, Pt, half, n)  # k₁ at t, X + (0.5 dt) k₁
        bad = bad | stage_sweep(xa, src, k2, xb, pf, frh, Pt, half, n)  # k₂ at t + dt/2, X + (0.5 dt) k₂
        bad = bad | stage_sweep(xb, src, k3, xa, pf, frh, Pt, dt, n)  # k₃ at t + dt/2, X + dt k₃
        bad = bad | stage_sweep(xa, src, k4, xb, pf, fr1, Pt, dt, n)  # k₄ at t + dt
        if bad or combine_sweep(src, k1, k2, k3, k4, dst, dt, n):
            break
        step += 1
    if (step - first) % 2 == 1:  # the state is in b
        a[:] = b
    return step


#: agent-steps a stretch of unrecorded steps has at least to be taken by :func:`advance`: below it
#: the calls from Python (≈ 30 µs) cost more than the SIMD path saves (≈ 5 µs an agent-step)
STRETCH_MIN = 32


def simulate(
    law_code, X, P, form, shapes, law, dist, t0, dt, nsteps, hold, continuous, record_every,
    S_cols, Xrec, Urec, Arec, Srec, trec, first=0, last=-1, nrec=0,
):  # fmt: skip
    """:func:`fleetform.sim.integrate.simulate` (the same arguments and return value, the same
    results bit for bit) for a continuous run: the recorded steps, the last one and any step where
    :func:`advance` stopped by the general loop, the stretches of unrecorded steps between them by
    :func:`advance`. Not :func:`eligible`: the general loop alone.

    A Python function, not a compiled one: a compiled caller of the general loop links and
    optimizes the whole loop again (≈ 50 s of compile); both compiled functions it calls release the
    GIL, so agent blocks still run side by side (sim/blocks.py)."""
    if last < 0:
        last = nsteps
    n = X.shape[0]
    if not continuous or not eligible(law_code, X, P, shapes, dist) or (record_every - 1) * n < STRETCH_MIN:
        return integrate.simulate(law_code, X, P, form, shapes, law, dist, t0, dt, nsteps, hold, continuous,
                                  record_every, S_cols, Xrec, Urec, Arec, Srec, trec, first, last, nrec)  # fmt: skip
    ws = make_workspace(n)
    pf = shape_vectors(shapes, t0, ws)
    Xn, Xa, Xb = np.empty_like(X), np.empty_like(X), np.empty_like(X)
    K = np.empty(4 * X.size)
    general = (law_code, X, P, form, shapes, law, dist, t0, dt, nsteps, hold, continuous, record_every,
               S_cols, Xrec, Urec, Arec, Srec, trec)  # fmt: skip
    step, general_at = first, -1
    while step < last:
        if step != general_at and step % record_every != 0:
            stop = min(last, (step // record_every + 1) * record_every)
            reached = advance(X, Xn, P, form, pf, t0, dt, step, stop, ws, K, Xa, Xb)
            if reached < stop:  # a step where some agent would stop: the general loop takes it
                general_at = reached
            step = reached
            continue
        # this one step by the general loop (with step + 1 = nsteps it also records step nsteps)
        done, code, agent, t, nrec = integrate.simulate(*general, step, step + 1, nrec)
        if code != 0 or done == nsteps:
            return done, code, agent, t, nrec
        step += 1
    if last == nsteps:  # step nsteps: recorded, no step after it
        return integrate.simulate(*general, nsteps, nsteps, nrec)
    return last, 0, -1, t0 + last * dt, nrec
