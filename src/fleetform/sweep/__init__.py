"""Sweeps and Monte Carlo runs on dask.distributed with zarr results (docs/sweeps.md).

:mod:`~fleetform.sweep.spec` (the spec: base scenario, ``--set`` axes, seeded draws),
:mod:`~fleetform.sweep.plan` (runs and batches, validated before any work),
:mod:`~fleetform.sweep.batch` (one batch = one compiled call), :mod:`~fleetform.sweep.summary`
(per-run reductions), :mod:`~fleetform.sweep.store` (zarr store, resume),
:mod:`~fleetform.sweep.engine` (Dask), :mod:`~fleetform.sweep.report` (figures, worst runs).
"""
