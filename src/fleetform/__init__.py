"""fleetform: formation tracking with mutually coupled quadrotors on SE(3) and unicycles on SE(2).

The Python API (:mod:`fleetform.api`) is available at the top level: ``fleetform.scenarios()``,
``fleetform.load(name_or_file, overrides)``, ``fleetform.check(scenario)``,
``fleetform.run(scenario)``, ``fleetform.save(scenario, path)``, ``fleetform.load_result(path)``,
``fleetform.sweep(spec, out)``.
"""

from ._version import __version__ as __version__

_API = ("check", "is_unicycle", "load", "load_result", "run", "save", "scenarios", "sweep")
#: classes re-exported at the top level, imported on first use
_CLASSES = {"Controller": "fleetform.control.controller", "FleetState": "fleetform.control.controller",
            "Commands": "fleetform.control.controller"}  # fmt: skip


def __getattr__(name: str):
    if name in _API:  # imported on first use: the compiled simulator loads only when needed
        from . import api

        return getattr(api, name)
    if name in _CLASSES:
        import importlib

        return getattr(importlib.import_module(_CLASSES[name]), name)
    raise AttributeError(f"module 'fleetform' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API, *_CLASSES])
