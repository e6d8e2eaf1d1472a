"""Sweeps and Monte Carlo runs on dask.distributed with zarr results (docs/sweeps.md).

:mod:`~fleetform.sweep.spec` (the spec: base scenario, ``--set`` axes, seeded draws),
:mod:`~fleetform.sweep.plan` (runs and batches, validated before any work),
:mod:`~fleetform.sweep.batch` (one batch = one compiled call), :mod:`~fleetform.sweep.summary`
(per-run reductions), :mod:`~fleetform.sweep.store` (zarr store, resume),
:mod:`~fleetform.sweep.engine` (Dask), :mod:`~fleetform.sweep.report` (figures, worst runs).
"""

import sys
import types


class _CallableModule(types.ModuleType):
    """``fleetform.sweep`` is this package once it is imported, and the API function before: the
    package calls through to :func:`fleetform.sweep.engine.sweep`, so ``fleetform.sweep(...)``
    works either way."""

    def __call__(self, spec, out=None, **kw):
        from .engine import sweep

        return sweep(spec, out, **kw)


sys.modules[__name__].__class__ = _CallableModule
