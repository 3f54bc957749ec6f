"""Does every Dask worker run the same stgmm-kit as this process? Checked before any task is sent.

A worker without the kit would fail every task with an import error deep inside the deserialisation of its
arguments; a worker with another version of the kit (or of its numerical dependencies) would compute other numbers.
:func:`worker_problems` asks every worker for its :func:`installation` and lists the workers that differ and how.
"""

from __future__ import annotations


__all__ = ["installation", "installation_problems", "worker_problems", "NUMERIC_PACKAGES"]

NUMERIC_PACKAGES = ("numpy", "scipy", "scikit-learn", "numba", "joblib")
"""Dependencies whose version can change computed numbers; a difference is a warning, not an error."""


def _make_probe():
    """The function that reports a process's installation, built so that it is pickled by value (it is local to
    this factory): it runs on a worker that cannot import stgmm_lib and raises ModuleNotFoundError there, and it
    imports nothing but the standard library (a worker's check takes milliseconds, not the kit's import time)."""

    def probe(packages: tuple[str, ...] = NUMERIC_PACKAGES) -> dict[str, object]:
        import hashlib
        import importlib.metadata
        import importlib.util
        from pathlib import Path

        spec = importlib.util.find_spec("stgmm_lib")
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError("No module named 'stgmm_lib'")
        root = Path(spec.origin).parent
        digest = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
        versions = {}
        for name in ("stgmm-kit", *packages):
            try:
                versions[name] = importlib.metadata.version(name)
            except importlib.metadata.PackageNotFoundError:
                versions[name] = "not installed"
        return {"stgmm-kit": versions.pop("stgmm-kit"), "source": digest.hexdigest()[:16], "packages": versions}

    return probe


_PROBE = _make_probe()


def installation() -> dict[str, object]:
    """What this process runs: ``{"stgmm-kit": version, "source": digest of the package's .py files,
    "packages": {name: version}}`` (names of :data:`NUMERIC_PACKAGES`)."""
    return _PROBE()


def installation_problems(local: dict, reports: dict[str, object]) -> tuple[list[str], list[str]]:
    """Compare the workers' :func:`installation` reports with this process's.

    Parameters
    ----------
    local : dict
        :func:`installation` of this process.
    reports : dict
        ``worker address -> installation dict``, or the exception the worker raised.

    Returns
    -------
    errors : list of str
        Workers that cannot import the kit or run another version or other sources of it.
    warnings : list of str
        Workers whose numerical dependencies have other versions.
    """
    errors, notes = [], []
    for worker, report in sorted(reports.items()):
        if isinstance(report, BaseException):
            errors.append(f"{worker} cannot import stgmm_lib ({type(report).__name__}: {report})")
            continue
        if report.get("stgmm-kit") != local["stgmm-kit"] or report.get("source") != local["source"]:
            errors.append(f"{worker} runs stgmm-kit {report.get('stgmm-kit')} (sources {report.get('source')}), "
                          f"this process {local['stgmm-kit']} (sources {local['source']})")
        other = {name: v for name, v in report.get("packages", {}).items() if local["packages"].get(name) != v}
        if other:
            notes.append(f"{worker}: " + ", ".join(f"{name} {v} (here {local['packages'].get(name)})"
                                                   for name, v in sorted(other.items())))
    return errors, notes


def worker_problems(client) -> tuple[list[str], list[str]]:
    """Ask every worker of a ``distributed.Client`` for its :func:`installation`; returns the
    :func:`installation_problems` (errors, warnings)."""
    return installation_problems(installation(), client.run(_PROBE, on_error="return"))
