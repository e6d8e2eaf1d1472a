"""The compiled loop's arrays are packed field by field over the fleet (sim/run.py: pack,
vehicles/params.py: pack_parameters, sim/model.py: initial_rotations): the same numbers, bit for
bit, as each agent's own ones (InitialState.rotation, np.linalg.inv of its J, its fields)."""

from __future__ import annotations

import dataclasses

import numpy as np

from conftest import random_agents, scenario
from fleetform.sim.model import InitialState, initial_rotations
from fleetform.sim.run import pack
from fleetform.vehicles import layout as L


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def test_fleet_packing_is_each_agents_own_arithmetic():
    rng = np.random.default_rng(5)
    agents = random_agents(rng, 60)  # random R, J, K_ν, K_ω, masses
    by_rpy = tuple(  # half of them given by roll-pitch-yaw instead, angles beyond ±π included
        dataclasses.replace(
            a,
            initial=InitialState(
                rho=a.initial.rho, nu=a.initial.nu, rpy=tuple(rng.uniform(-4, 4, 3)), omega=a.initial.omega
            ),
        )  # fmt: skip
        for a in agents[::2]
    )
    mixed = tuple(x for pair in zip(by_rpy, agents[1::2], strict=True) for x in pair)
    sc = scenario(mixed)
    X0, P, _, shapes, _ = pack(sc)
    R = initial_rotations([a.initial for a in sc.agents])
    for i, a in enumerate(sc.agents):
        own = a.initial.rotation()
        assert np.array_equal(_bits(R[i]), _bits(own)) and np.array_equal(
            _bits(X0[i, L.ROT : L.ROT + 9]), _bits(own.ravel())
        )
        for col, v in ((L.RHO, a.initial.rho), (L.NU, a.initial.nu), (L.OMEGA, a.initial.omega)):
            assert np.array_equal(_bits(X0[i, col : col + 3]), _bits(v))
        q, k = a.params, a.gains
        assert np.array_equal(_bits(P[i, L.P_JINV : L.P_JINV + 9]), _bits(np.linalg.inv(q.inertia).ravel()))
        assert np.array_equal(_bits(P[i, L.P_J : L.P_J + 9]), _bits(q.inertia.ravel()))
        assert np.array_equal(_bits(P[i, L.P_KNU : L.P_KNU + 9]), _bits(k.K_nu.ravel()))
        assert np.array_equal(_bits(P[i, L.P_KOM : L.P_KOM + 9]), _bits(k.K_omega.ravel()))
        assert (P[i, L.P_M], P[i, L.P_KRHO], P[i, L.P_KAPPA], P[i, L.P_PSAT]) == (
            q.mass,
            k.k_rho,
            k.kappa,
            k.p,
        )
        assert tuple(P[i, L.P_KS : L.P_KS + 3]) == k.k_s
        assert np.array_equal(shapes[i], a.shape.params)
    assert len({tuple(P[i, L.P_JINV : L.P_JINV + 9]) for i in range(len(mixed))}) == len(
        mixed
    )  # not one agent's
