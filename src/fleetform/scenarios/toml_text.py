"""A small TOML writer for scenario files: scalars and inline values, with long arrays of arrays
one item per line. Shared by the reader (values in error messages) and the writer."""

from __future__ import annotations

import tomli_w

LINE = 100  # longest line written before arrays and signals are broken up


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))  # round-trips exactly; nan / inf are valid TOML floats
    if isinstance(v, str):
        return tomli_w.dumps({"x": v})[4:-1]
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _value(v, indent: str = "", flat: bool = False) -> str:
    """A TOML value; a long array of arrays or tables gets one item per line (never inside an
    inline table, which TOML keeps on one line)."""
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x, flat=True)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, list | tuple):
        inner = indent + "    "
        items = [_value(x, inner, flat=True) for x in v]
        one_line = "[" + ", ".join(items) + "]"
        nested = any(isinstance(x, list | tuple | dict) for x in v)
        if flat or not nested or len(one_line) + len(indent) <= LINE - 12:
            return one_line
        return "[\n" + "".join(f"{inner}{x},\n" for x in items) + f"{indent}]"
    return _scalar(v)
