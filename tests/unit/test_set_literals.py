"""``--set`` values: numbers in parentheses (what a sweep writes for its vectors and matrices) are
read by the JSON parser for speed; that reading must give exactly what ``ast.literal_eval`` gives
(the same numbers, bit for bit, the same nesting of tuples), and every other form must still go to
literal_eval."""

from __future__ import annotations

import ast

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios.catalog import resolve
from fleetform.scenarios.registry import _literal, override
from fleetform.sweep.spec import literal


def same(a, b) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return np.float64(a).view(np.int64) == np.float64(b).view(np.int64)  # −0.0 ≠ 0.0 here
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    "raw",
    ["(1, 2)", "((0.5, -1e-3), (3, 4))", "(1,)", "5", "-0.0", "(-0.0, 0.0)", "()", "1E400", "(-1e-400, 2)",
     "(.5, 1)", "(1., 2)", "(+1, 2)", "(1.0000000000000002, 0.1, 5e-324)", "((1, 2), (3,))", "(1 , 2 )",
     "[1, 2]", "(1, (2, (3, 4.5)))", "(0x10, 2)", "(1_000, 2)", "(nan, 1)", "'a'", "(1, 2,)"],
)  # fmt: skip
def test_the_json_reading_is_literal_eval(raw):
    try:
        want = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        with pytest.raises(ParameterError, match="cannot parse"):
            _literal(raw, "k")
        return
    assert same(_literal(raw, "k"), want)


def test_random_vectors_and_matrices_round_trip_exactly():
    rng = np.random.default_rng(7)
    for _ in range(300):
        shape = [(3,), (3, 3), (2, 4), (1,)][rng.integers(4)]
        v = rng.standard_normal(shape) * 10.0 ** rng.integers(-300, 300, size=shape)
        v[rng.random(shape) < 0.1] = -0.0
        value = tuple(map(tuple, v.tolist())) if v.ndim == 2 else tuple(v.tolist())
        text = literal(value)
        assert same(_literal(text, "k"), ast.literal_eval(text))
        assert same(_literal(text, "k"), value)


def test_a_matrix_set_on_a_scenario_is_the_matrix():
    R = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    sc = override(resolve("thesis-4.3-single"), [f"agents.0.initial.R={literal(R)}"])
    assert np.array_equal(sc.agents[0].initial.R, np.array(R)) and sc.agents[0].initial.R.dtype == float
