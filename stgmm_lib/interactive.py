"""Sliders in the notebooks: a figure a student redraws by moving a parameter, with a static fallback.

:func:`explore` draws a figure once with the default values in every kernel, so papermill, nbval, the book and
a kernel without ipywidgets all keep a plain figure. In a Jupyter kernel that a person runs (not a batch run, which
sets ``STGMM_PLAIN_PROGRESS=1``, see :mod:`stgmm_lib.notebook`) with ipywidgets installed, the figure is drawn
inside ``ipywidgets.interactive`` instead, with one slider (or drop-down) per parameter, and is redrawn when a
slider is released.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from .notebook import PLAIN_PROGRESS, _env_flag, _in_kernel, _widgets_available

__all__ = ["explore", "widgets_live", "slider"]


def widgets_live() -> bool:
    """Whether sliders are shown: a Jupyter kernel, not a batch run (``STGMM_PLAIN_PROGRESS``), with ipywidgets."""
    return _env_flag(PLAIN_PROGRESS) is not True and _in_kernel() and _widgets_available()


def _default(spec: Any) -> Any:
    if isinstance(spec, tuple):
        if len(spec) != 4:
            raise ValueError(f"a slider is (min, max, step, value), got {spec!r}")
        return spec[3]
    if isinstance(spec, Sequence) and not isinstance(spec, str) and len(spec) > 0:
        return spec[0]
    raise ValueError(f"a parameter is a slider (min, max, step, value) or a non-empty list of choices, got {spec!r}")


def slider(name: str, spec: Any):
    """The widget for one parameter: an IntSlider or FloatSlider for ``(min, max, step, value)``, a Dropdown for a
    list of choices (the first is the default); redrawn on release (``continuous_update=False``)."""
    import ipywidgets as widgets

    default = _default(spec)
    if not isinstance(spec, tuple):
        return widgets.Dropdown(options=list(spec), value=default, description=name)
    low, high, step, value = spec
    kind = widgets.IntSlider if all(isinstance(v, int) for v in spec) else widgets.FloatSlider
    return kind(min=low, max=high, step=step, value=value, description=name, continuous_update=False,
                style={"description_width": "initial"})


def explore(draw: Callable[..., Any], **parameters: Any) -> None:
    """Draw ``draw(**defaults)`` once, or, in a live Jupyter kernel, under sliders that redraw it.

    Parameters
    ----------
    draw : callable
        Draws the figure (and may print) for keyword arguments named as ``parameters``; it ends with
        ``plt.show()``.
    **parameters
        For each argument of ``draw``: ``(min, max, step, value)`` for a slider (integers give an integer slider),
        or a list of choices for a drop-down whose first entry is the default.

    Notes
    -----
    Returns None, so that the widget, displayed here, is not displayed a second time as the cell's value.

    Raises
    ------
    ValueError
        If a parameter is neither a slider nor a list of choices.
    """
    defaults = {name: _default(spec) for name, spec in parameters.items()}
    if not widgets_live():
        draw(**defaults)
        return
    import ipywidgets as widgets
    from IPython.display import display

    panel = widgets.interactive(draw, **{name: slider(name, spec) for name, spec in parameters.items()})
    display(panel)
