"""What every vehicle kind's result shares: its kind, fault, outputs and files.

A result is data — arrays of a run under thesis names, with its scenario, fault and analysis —
and :meth:`Result.to_dataset` is its self-describing :class:`xarray.Dataset`. A subclass per
vehicle kind (:class:`fleetform.sim.result.SimResult` for quadrotors,
:class:`fleetform.unicycle.result.UnicycleResult` for unicycles) holds the packed arrays and the
vehicle-specific variables; this base gives them one interface:

- ``vehicle`` (class attribute): the kind's name in :data:`fleetform.vehicles.kind.VEHICLES`,
  also the dataset attribute ``vehicle``;
- ``ok``; ``to_dataset()`` (subclass); ``from_dataset(ds, source)`` (subclass classmethod);
- ``to_netcdf(path)`` / ``from_netcdf(path)`` (:mod:`fleetform.sim.dataset`), ``to_csv(path)`` /
  ``to_mat(path)`` (:mod:`fleetform.sim.export`);
- ``plot(outdir)``, ``animate(path, **kw)``, ``report(path, **kw)``: outputs looked up by name
  (:func:`fleetform.outputs.output`), so results never import viz.

:func:`fleetform.vehicles.kind.load_result` reads any kind's result file back (it dispatches on
the file's ``vehicle`` attribute).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from ..outputs import output

__all__ = ["Result"]


class Result:
    """Base of every result (see the module doc)."""

    vehicle: ClassVar[str] = ""
    fault: dict | None

    @property
    def ok(self) -> bool:
        return self.fault is None

    def to_dataset(self):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    @classmethod
    def from_dataset(cls, ds, source: str = "dataset"):  # pragma: no cover
        raise NotImplementedError

    # --- files ---
    def to_netcdf(self, path) -> Path:
        """Write :meth:`to_dataset` to ``path`` (netCDF4/HDF5, compressed, atomic;
        :func:`fleetform.sim.dataset.write_dataset`). Creates the parent directory."""
        from .dataset import write_dataset

        return write_dataset(self.to_dataset(), path)

    @classmethod
    def from_netcdf(cls, path):
        """The result saved by :meth:`to_netcdf`, rebuilt losslessly (:meth:`from_dataset`); any
        kind's file: :func:`fleetform.vehicles.kind.load_result`."""
        from .dataset import load_netcdf

        ds = load_netcdf(path)
        found = str(ds.attrs.get("vehicle", "quadrotor"))
        if found != cls.vehicle:
            from ..errors import ParameterError

            raise ParameterError(f"{path}: a {found} result, not a {cls.vehicle} result")
        return cls.from_dataset(ds, str(path))

    def to_csv(self, path) -> Path:
        """Write the run as one long CSV table (:func:`fleetform.sim.export.to_csv`)."""
        from .export import to_csv

        return to_csv(self.to_dataset(), path)

    def to_mat(self, path) -> Path:
        """Write the run as a MATLAB .mat file (:func:`fleetform.sim.export.to_mat`)."""
        from .export import to_mat

        return to_mat(self.to_dataset(), path)

    # --- outputs (python-control style conveniences; the drawing lives in viz) ---
    def plot(self, outdir, **kw) -> list[Path]:
        """Write the figures of this run into ``outdir`` (atomic; PNG, with ``formats=("png", "pdf")``
        also PDF); returns the paths.
        Quadrotors: error norms and paths, and for a fleet the thesis's Figures 4.3–4.7;
        unicycles: Figure 3.2-like errors and paths, and the wheel forces
        (:func:`fleetform.viz.figures.plot_result`)."""
        return output("plot")(self, outdir, **kw)

    def animate(self, path, **kw) -> Path:
        """Write an animation (GIF, or MP4 with ffmpeg): 3D for quadrotors, the plane for
        unicycles (:func:`fleetform.viz.animate.animate`)."""
        return output("animate")(self, path, **kw)

    def report(self, path, **kw) -> Path:
        """Write the interactive HTML report (:func:`fleetform.viz.html.write_html_report`)."""
        return output("report")(self, path, **kw)
