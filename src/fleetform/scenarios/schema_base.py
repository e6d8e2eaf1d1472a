"""The building blocks of the scenario-file schema (:mod:`fleetform.scenarios.schema`): the leaf
types that check one value on its own (:class:`Check`: numbers, vectors, matrices, ranges, with the
text the reference page shows for them) and :func:`F`, a pydantic field carrying its meaning, unit
and documented default. Imports nothing of the schema's tables, the file reader or the writer."""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import PydanticCustomError, PydanticUndefined, core_schema

from ..reference import signals as sig

#: agent names: letters, digits, ``_`` and ``-`` (they appear in ``--set agents.NAME.…`` keys)
NAME_PATTERN = re.compile(r"^[^\W][\w\-]*$")

# --- leaf types ---------------------------------------------------------------------------------


def _fail(message: str):
    raise PydanticCustomError("fleetform", message)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _numbers(v, what: str) -> list:
    if not isinstance(v, list) or not all(_is_number(x) for x in v):
        _fail(f"must be {what}")
    if not all(math.isfinite(x) for x in v):
        _fail("must be finite numbers")
    return v


@dataclass(frozen=True)
class Check:
    """A leaf type of the schema: a pydantic validator with the text that the reference shows.

    kind: ``number`` (int or float, kept as written), ``integer``, ``vector`` (``length`` numbers),
    ``values`` (a number or a non-empty array of numbers), ``matrix`` (a number ×I, three numbers
    (diagonal) or three rows of three), ``matrix2`` (the same in the plane: a number, two numbers
    or two rows of two), ``rows`` (three rows of three), ``name``, ``t_off`` (a number or "inf"),
    ``order`` (a number, or "linear" read as None: the saturation order of the unicycle gains),
    ``signal`` (see the page), ``poly`` / ``table_rows`` (the terms form).
    """

    kind: str
    gt: float | None = None
    ge: float | None = None
    length: int | None = None
    lo: int | None = None
    hi: int | None = None

    def __get_pydantic_core_schema__(self, source_type, handler):
        return core_schema.no_info_plain_validator_function(self)

    # the text of the reference page
    def type_text(self) -> str:
        return {
            "number": "number",
            "integer": "integer",
            "vector": f"array of {self.length} numbers",
            "values": "number or array of numbers",
            "matrix": "number, 3 numbers or 3×3",
            "matrix2": "number, 2 numbers or 2×2",
            "order": 'number or "linear"',
            "rows": "3×3 (three rows)",
            "name": "string",
            "t_off": 'number or "inf"',
            "signal": "signal",
            "poly": "array of arrays of 1–10 numbers",
            "table_rows": f"array of arrays of {self.length} numbers",
        }[self.kind]

    def rule_text(self) -> str:
        rules = []
        if self.gt is not None:
            rules.append(f"> {self.gt:g}")
        if self.ge is not None:
            rules.append(f"≥ {self.ge:g}")
        if self.lo is not None:
            rules.append(f"{self.lo}..{self.hi}")
        if self.kind == "name":
            rules.append("letters, digits, _ and -")
        if self.kind in (
            "number",
            "vector",
            "values",
            "matrix",
            "matrix2",
            "order",
            "rows",
            "poly",
            "table_rows",
        ):
            rules.append("finite")
        return ", ".join(rules)

    def __call__(self, v):
        k = self.kind
        if k == "number":
            if not _is_number(v):
                _fail("must be a number")
            if not math.isfinite(v):
                _fail("must be finite")
            self._range(v)
            return v
        if k == "integer":
            if not isinstance(v, int) or isinstance(v, bool):
                _fail("must be an integer")
            if self.lo is not None and not self.lo <= v <= self.hi:
                _fail(f"must be an integer in {self.lo}..{self.hi}")
            self._range(v)
            return v
        if k == "vector":
            _numbers(v, f"an array of {self.length} numbers")
            if len(v) != self.length:
                _fail(f"must be {self.length} numbers")
            if self.ge is not None and not all(x >= self.ge for x in v):
                _fail(f"must all be ≥ {self.ge:g}")
            return list(v)
        if k == "values":
            if _is_number(v):
                v = [v]
            _numbers(v, "a number or a non-empty array of numbers")
            if not v:
                _fail("must be a number or a non-empty array of numbers")
            return list(v)
        if k == "matrix":
            if _is_number(v):
                if not math.isfinite(v):
                    _fail("must be finite")
                return v
            if isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v):
                return _numbers(v, "")
            return self._rows(v, "a number (×I), 3 numbers (diagonal) or 3 rows of 3 numbers")
        if k == "matrix2":
            if _is_number(v):
                if not math.isfinite(v):
                    _fail("must be finite")
                return v
            if isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v):
                return _numbers(v, "")
            return self._rows(v, "a number (×I), 2 numbers (diagonal) or 2 rows of 2 numbers", 2)
        if k == "order":
            if v == "linear":
                return None  # the linear virtual input (3.25): UnicycleGains(p=None)
            if not _is_number(v):
                _fail('must be a number ≥ 1 or "linear"')
            if not math.isfinite(v):
                _fail("must be finite")
            self._range(v)
            return v
        if k == "rows":
            return self._rows(v, "3 rows of 3 numbers")
        if k == "name":
            if not isinstance(v, str):
                _fail("must be a string")
            if not NAME_PATTERN.match(v):
                _fail("must be a non-empty name of letters, digits, _ and - (it is used in --set keys)")
            return v
        if k == "t_off":
            if v == "inf" or (isinstance(v, float) and v == math.inf):
                return math.inf
            if not _is_number(v) or not math.isfinite(v):
                _fail('must be a finite number or "inf"')
            return v
        if k == "signal":
            if _is_number(v) or isinstance(v, dict):
                return v
            if (
                isinstance(v, list)
                and v
                and (all(_is_number(x) for x in v) or all(isinstance(x, dict) for x in v))
            ):
                return v
            _fail(
                "must be a signal: a number, an array of numbers (a constant), a table with a 'kind' or an array of such tables (their sum)"
            )
        if k == "poly":
            if not isinstance(v, list) or not v or not all(isinstance(r, list) for r in v):
                _fail("must be an array with one array of coefficients c0, c1, … per component")
            for r in v:
                _numbers(r, "arrays of numbers")
                if not 1 <= len(r) <= sig.NPOLY:
                    _fail(f"each component needs 1..{sig.NPOLY} coefficients c0..c9")
            return v
        if k == "table_rows":
            if not isinstance(v, list) or not v or not all(isinstance(r, list) for r in v):
                _fail(f"must be an array with one array of {self.length} numbers per component")
            for r in v:
                _numbers(r, "arrays of numbers")
                if len(r) != self.length:
                    _fail(f"must be an array with one array of {self.length} numbers per component")
            return v
        raise AssertionError(k)

    def _range(self, v) -> None:
        if self.gt is not None and not v > self.gt:
            _fail(f"must be > {self.gt:g}")
        if self.ge is not None and not v >= self.ge:
            _fail(f"must be ≥ {self.ge:g}")

    @staticmethod
    def _rows(v, what: str, n: int = 3):
        if not (isinstance(v, list) and len(v) == n and all(isinstance(r, list) and len(r) == n for r in v)):
            _fail(f"must be {what}")
        for r in v:
            _numbers(r, what)
        return v


Number = Annotated[Any, Check("number")]
Positive = Annotated[Any, Check("number", gt=0)]
NonNegative = Annotated[Any, Check("number", ge=0)]
Vec3 = Annotated[Any, Check("vector", length=3)]
Vec2 = Annotated[Any, Check("vector", length=2)]
Matrix = Annotated[Any, Check("matrix")]
SignalSpec = Annotated[Any, Check("signal")]
Values = Annotated[Any, Check("values")]


# --- documentation of fields ----------------------------------------------------------------------


def _doc_default(cls, name: str):
    """The default of dataclass field ``cls.name`` (the value a file that leaves it out gets)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()


def F(meaning: str, unit: str = "", default=PydanticUndefined, *, lib=None, show: str | None = None, **kw):
    """A documented field. ``lib = (Dataclass, field)``: left out, the field takes that dataclass's
    default (documented from it); ``default``: an explicit pydantic default; neither: required."""
    extra = {"unit": unit, "lib": lib, "show": show}
    if lib is not None:
        default = None
    return Field(default=default, description=meaning, json_schema_extra=extra, **kw)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    def given(self) -> dict:
        """The fields written in the file (not those left to defaults), in schema order."""
        return {k: getattr(self, k) for k in type(self).model_fields if k in self.model_fields_set}
