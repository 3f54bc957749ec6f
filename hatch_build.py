"""Wheel build hook: the notebooks as package data of ``stgmm_lib`` (``stgmm_lib/notebooks/``).

The repository keeps the notebooks in ``notebooks/`` at its top level, each beside its percent source, with the
quick-mode outputs that nbval compares (about 3 MB compressed, mostly figures). The wheel carries every
``NN_name.ipynb`` with its outputs cleared, its percent source ``NN_name.py`` and ``notebooks/README.md``:
``stgmm reproduce`` and ``stgmm student`` run them as they are, ``stgmm notebooks --out DIR`` copies them into a
working folder. The sdist carries ``notebooks/`` unchanged.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

PACKAGED = "stgmm_lib/notebooks"
"""Where the notebooks go inside the wheel."""


def cleared_notebook(text: str) -> str:
    """A notebook's JSON with every code cell's outputs and execution count cleared, written as nbformat writes."""
    nb = json.loads(text)
    for cell in nb["cells"]:
        if cell.get("cell_type") == "code":
            cell["outputs"], cell["execution_count"] = [], None
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


class CustomBuildHook(BuildHookInterface):
    """Adds the notebooks, cleared of outputs, to a standard (non-editable) wheel."""

    def initialize(self, version: str, build_data: dict) -> None:
        if self.target_name != "wheel" or version == "editable":
            return  # an editable install runs the notebooks of the checkout (stgmm_lib.notebook_files)
        source = Path(self.root) / "notebooks"
        books = sorted(source.glob("[0-9][0-9]_*.ipynb"))
        if not books:
            raise RuntimeError(f"no notebooks NN_*.ipynb in {source}: the wheel would have none")
        self._scratch = Path(tempfile.mkdtemp(prefix="stgmm_wheel_notebooks_"))
        for book in books:
            script = book.with_suffix(".py")
            if not script.is_file():
                raise RuntimeError(f"{book.name} has no percent source {script.name}")
            cleared = self._scratch / book.name
            cleared.write_text(cleared_notebook(book.read_text(encoding="utf-8")), encoding="utf-8")
            build_data["force_include"][str(cleared)] = f"{PACKAGED}/{book.name}"
            build_data["force_include"][str(script)] = f"{PACKAGED}/{script.name}"
        build_data["force_include"][str(source / "README.md")] = f"{PACKAGED}/README.md"

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        scratch = getattr(self, "_scratch", None)
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
