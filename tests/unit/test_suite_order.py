"""The suite's hand-out order (tests/conftest.py) names test files that exist, each once: a renamed
file would silently drop out of it (and, from INDEPENDENT_FILES, wait for the cache fill again)."""

from __future__ import annotations

from pathlib import Path

from conftest import INDEPENDENT_FILES, LONG_FILES, ORDER


def test_the_order_names_existing_files_once():
    tests = Path(__file__).resolve().parents[1]
    order = ORDER
    assert len(order) == len(LONG_FILES) + len(INDEPENDENT_FILES)
    assert len(set(order)) == len(order)
    missing = [name for name in order if not (tests / name).is_file()]
    assert not missing, missing
