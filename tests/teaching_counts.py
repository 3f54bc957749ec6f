"""What makes a notebook teach, counted from its percent script: method cells, equations, Try-it prompts, graded
exercises and the markdown-to-code line ratio.

Run it to print the table of every notebook (``.venv/bin/python tests/teaching_counts.py [NN ...]``);
``tests/test_teaching_counts.py`` checks the thresholds.

* **method cells**: code cells outside the exercises that check something with an ``assert`` statement (the
  few-line method checked against the library on the same input);
* **equations**: display equations (``$$ ... $$``) and inline formulas with a relation sign (``$a = b$``,
  ``$x \\le y$``) in markdown cells; a lone symbol such as ``$\\lambda$`` does not count;
* **Try it**: markdown cells with a ``**Try it.**`` prompt;
* **exercises**: nbgrader autograder cells (``grade: true``);
* **markdown / code**: non-empty lines of markdown cells over non-empty lines of code cells;
* **note lines**: lines of string literals passed to ``ctx.note`` (narrative rendered from code).
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import jupytext

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

THRESHOLDS = {"method_cells": 1, "equations": 3, "try_it": 2, "exercises": 2, "markdown_code_ratio": 0.6}
"""The least every notebook should have."""

_DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.S)
_INLINE = re.compile(r"(?<![\\$])\$(?!\$)(.+?)(?<![\\$])\$(?!\$)", re.S)
_RELATION = re.compile(r"=|\\le\b|\\ge\b|\\leq|\\geq|<|>|\\leftarrow|\\approx|\\propto|\\sim\b")


@dataclass(frozen=True)
class TeachingCounts:
    """The counts of one notebook (see the module docstring)."""

    notebook: str
    method_cells: int
    equations: int
    try_it: int
    exercises: int
    markdown_lines: int
    code_lines: int
    note_lines: int

    @property
    def markdown_code_ratio(self) -> float:
        return self.markdown_lines / max(self.code_lines, 1)

    def shortfalls(self) -> list[str]:
        """The thresholds this notebook does not meet, as readable strings."""
        values = {**asdict(self), "markdown_code_ratio": self.markdown_code_ratio}
        return [f"{name} {values[name]:.2f} < {least}" if isinstance(least, float) else f"{name} {values[name]} < {least}"
                for name, least in THRESHOLDS.items() if values[name] < least]


def _has_assert(source: str) -> bool:
    try:
        tree = ast.parse(source)
    except SyntaxError:  # IPython magics: fall back to the text
        return bool(re.search(r"^\s*assert\b", source, re.M))
    return any(isinstance(node, ast.Assert) for node in ast.walk(tree))


def _note_lines(source: str) -> int:
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return 0
    lines = set()
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "note"):
            for arg in node.args:
                for part in ast.walk(arg):
                    if isinstance(part, (ast.Constant, ast.JoinedStr)) and part.lineno is not None:
                        lines.update(range(part.lineno, (part.end_lineno or part.lineno) + 1))
    return len(lines)


def count_equations(markdown: str) -> int:
    """Display equations plus inline formulas that state a relation."""
    displays = _DISPLAY.findall(markdown)
    rest = _DISPLAY.sub(" ", markdown)
    inline = [m for m in _INLINE.findall(rest) if _RELATION.search(m)]
    return len(displays) + len(inline)


def teaching_counts(script: Path) -> TeachingCounts:
    """Count the teaching elements of one notebook's percent script."""
    cells = jupytext.read(script).cells
    method = equations = try_it = exercises = md_lines = code_lines = notes = 0
    for cell in cells:
        nonempty = sum(1 for line in cell.source.splitlines() if line.strip())
        grader = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "markdown":
            md_lines += nonempty
            equations += count_equations(cell.source)
            try_it += "**Try it.**" in cell.source
        elif cell.cell_type == "code":
            code_lines += nonempty
            notes += _note_lines(cell.source)
            if grader.get("grade"):
                exercises += 1
            elif not grader and _has_assert(cell.source):
                method += 1
    return TeachingCounts(script.stem, method, equations, try_it, exercises, md_lines, code_lines, notes)


def counts_table(numbers: list[str] | None = None) -> str:
    """A markdown table of the counts of the notebooks (all, or those whose number is in ``numbers``)."""
    scripts = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py"))
    if numbers:
        scripts = [s for s in scripts if s.name[:2] in numbers]
    header = ("| notebook | method cells | equations | Try it | exercises | markdown / code lines | ratio "
              "| note lines | meets the counts |\n|---|---|---|---|---|---|---|---|---|")
    rows = []
    for script in scripts:
        c = teaching_counts(script)
        short = c.shortfalls()
        rows.append(f"| {c.notebook} | {c.method_cells} | {c.equations} | {c.try_it} | {c.exercises} "
                    f"| {c.markdown_lines} / {c.code_lines} | {c.markdown_code_ratio:.2f} | {c.note_lines} "
                    f"| {'yes' if not short else 'no: ' + ', '.join(short)} |")
    return "\n".join([header, *rows])


if __name__ == "__main__":
    print(counts_table(sys.argv[1:] or None))
