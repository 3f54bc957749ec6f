"""Every notebook teaches: a method cell checked by an assert, equations, Try-it prompts, graded exercises and at
least 0.6 lines of narrative per line of code (counted by ``tests/teaching_counts.py``)."""

from pathlib import Path

import pytest

from teaching_counts import NOTEBOOKS, count_equations, teaching_counts

SCRIPTS = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize(
    "script",
    SCRIPTS,
    ids=[s.stem for s in SCRIPTS],
)
def test_notebook_meets_the_teaching_counts(script: Path):
    counts = teaching_counts(script)
    assert not counts.shortfalls(), f"{script.name}: {', '.join(counts.shortfalls())}"


def test_equations_are_relations_or_display_math():
    text = "A symbol $\\lambda$, a relation $a = b$, a bound $x \\le 1$ and\n$$y = \\sum_i x_i$$\nand $$z$$."
    assert count_equations(text) == 4
    assert count_equations("no math here, and \\$ escaped") == 0
