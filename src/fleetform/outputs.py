"""The outputs a result can write of itself — figures, animation, interactive report — found by
name, so that results never import the code that draws them.

Results are data (:mod:`fleetform.sim.result`); :mod:`fleetform.viz` reads them. The conveniences
``result.plot(outdir)``, ``result.animate(path)`` and ``result.report(path)`` call
:func:`output`, which returns the function registered for that output: one registered with
:func:`register` (e.g. by a plug-in), else an entry point of the group ``fleetform.outputs``
(``"plot = package.module:function"``, declared in a distribution's metadata), else the
package's own default below — a ``"module:function"`` name resolved on first use. The results
layer therefore has no import edge to viz (tests/unit/test_architecture.py reads the import graph):
viz plugs into results, like a plotting backend, and the one-way flow results → viz holds.

Every output function takes the result first: ``plot(result, outdir, *, formats=("png",)) -> list[Path]``,
``animate(result, path, **kw) -> Path``, ``report(result, path, **kw) -> Path``. One function
serves every vehicle kind (it reads ``result.vehicle``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

__all__ = ["DEFAULTS", "ENTRY_POINT_GROUP", "output", "register"]

#: entry-point group where other distributions may register outputs
ENTRY_POINT_GROUP = "fleetform.outputs"

#: the package's own outputs, by name → "module:function"
DEFAULTS = {
    "plot": "fleetform.viz.figures:plot_result",
    "animate": "fleetform.viz.animate:animate",
    "report": "fleetform.viz.html:write_html_report",
}

_REGISTERED: dict[str, Callable] = {}


def register(name: str, function: Callable) -> None:
    """Make ``function`` the output ``name`` (overrides entry points and defaults)."""
    if not callable(function):
        raise TypeError(f"output {name!r}: {function!r} is not callable")
    _REGISTERED[name] = function


def _entry_point(name: str) -> Callable | None:
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()
    return None


def output(name: str) -> Callable:
    """The function of output ``name`` (see the module doc); KeyError for an unknown name."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    fn = _entry_point(name)
    if fn is None:
        if name not in DEFAULTS:
            raise KeyError(f"no output named {name!r} (known: {', '.join(sorted(DEFAULTS))})")
        module, _, attr = DEFAULTS[name].partition(":")
        fn = getattr(importlib.import_module(module), attr)
    _REGISTERED[name] = fn
    return fn
