"""What a quadrotor run records of the controller's scratch row S (layout
:mod:`fleetform.vehicles.layout`): the columns by name, their packed order and offsets.

:func:`fleetform.sim.run.run` records ``S[:, REC_S_COLS]``; :class:`fleetform.sim.result.SimResult`
reads them back by name; :mod:`fleetform.sim.dataset` names the ones the dataset also holds."""

from __future__ import annotations

import numpy as np

from ..vehicles import layout as L

__all__ = ["REC_OFFSETS", "REC_S", "REC_S_COLS"]

#: scratch columns of the controller that a run records, by name (offset, width)
REC_S = {
    "rho_r": (L.S_RHO_R, 3),
    "rho_r_dot": (L.S_RHO_R + 3, 3),
    "R_r": (L.S_R_R, 9),
    "omega_r": (L.S_OM_R, 3),
    "f_r": (L.S_F_R, 1),
    "rho_e": (L.S_RHO_E, 3),
    "nu_e": (L.S_NU_E, 3),
    "u": (L.S_U, 3),
    "u_cmd": (L.S_UT, 3),
    "a": (L.S_A, 3),
}
REC_S_COLS = np.concatenate([np.arange(o, o + w) for o, w in REC_S.values()]).astype(np.int64)
REC_OFFSETS: dict[str, tuple[int, int]] = {}
_c = 0
for _k, (_o, _w) in REC_S.items():
    REC_OFFSETS[_k] = (_c, _w)
    _c += _w
_OFF = REC_OFFSETS
