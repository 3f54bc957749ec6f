"""Every notebook's parameters cell parses for papermill: every name it assigns is a parameter papermill sees."""

from __future__ import annotations

import ast
import logging
from pathlib import Path

import nbformat
import papermill
import pytest

from stgmm_lib.cli import BASE_PARAMETERS

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def assigned_names(notebook: Path) -> list[str]:
    """Names the parameters cell assigns, read with Python's own parser."""
    cell = next(c for c in nbformat.read(str(notebook), as_version=4).cells if "parameters" in c.metadata.get("tags", []))
    return [target.id for node in ast.parse(cell.source).body if isinstance(node, ast.Assign)
            for target in node.targets if isinstance(target, ast.Name)]


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_papermill_sees_every_declared_parameter(notebook):
    records = _Records()
    logger = logging.getLogger("papermill")
    logger.addHandler(records)
    try:
        seen = papermill.inspect_notebook(str(notebook))
    finally:
        logger.removeHandler(records)
    declared = assigned_names(notebook)
    assert declared, f"{notebook.name} has no parameters"
    missing = [name for name in declared if name not in seen]
    assert not missing, f"{notebook.name}: papermill does not see {missing} (a comment with '=' or a quote?)"
    assert set(seen) == set(declared)
    assert not [m for m in records.messages if "Unable to parse" in m]
    assert set(BASE_PARAMETERS) <= set(seen)


def test_the_chapter3_statistics_notebooks_take_a_trajectory_table():
    for number in ("04", "05"):
        notebook = next(p for p in NOTEBOOKS if p.name.startswith(number))
        assert papermill.inspect_notebook(str(notebook))["trajectories"]["default"] == "None"
