"""The choices of the adaptation experiment that the thesis leaves open, as one settings object (thesis 4.2-4.3).

The thesis fixes α, λ, γ, Static_AS's ε = 0.1 and 2000-trial abort, Dynamic_AS's δ = 0.3 and C = 150
(:data:`~stgmm_lib.rl.adaptation.THESIS_PARAMETERS`). Everything else that decides the trial counts is a field of
:class:`AdaptationSettings`; ``environment_docs/rl_adaptation_task.md`` gives, for every field, the thesis line it
reads. :data:`DEFAULT_SETTINGS` is the kit's reading; :data:`SETTINGS_VARIANTS` holds it and the alternatives the
sensitivity table (:mod:`~stgmm_lib.rl.sensitivity`) runs, among them ``"previous"``, the kit's reading before
(optimistic zero values, ε once per trial on values in metres, replacing traces, the regenerated entrance order).

*Initial value.* ``"start_return"``: every action value starts at ``Q0 = -d0 / (1 - γ)``, ``d0 = ||s* - s_0||`` the
distance of the unadapted grasp point from the goal (mm): the discounted return of a learner that never gets
closer than where it starts (γ = 0.9: ``Q0 = -10 d0``). ``"zero"``: 0, optimistic under the all-negative reward.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

__all__ = [
    "AdaptationSettings",
    "DEFAULT_SETTINGS",
    "SETTINGS_VARIANTS",
    "DYNAMIC_ONLY_FIELDS",
    "THESIS_PARAMETERS",
    "THESIS_TABLE_2_MOC",
    "start_return",
]

THESIS_PARAMETERS = {"alpha": 0.5, "lam": 0.9, "gamma": 0.9, "static_epsilon": 0.1, "abort_after": 2000,
                     "delta": 0.3, "C": 150.0}
"""Parameters of thesis section 4.3.4."""

THESIS_TABLE_2_MOC = (5.16, 19.80, 44.81, 0.09, 30.09, 0.04)
"""MoC of J1..J6 printed in thesis Table 2, percent: the thesis's entrance order J2, J5, J3 (highest
``mu = 1 - MoC`` first) comes from it."""

INITIAL_VALUES = ("start_return", "zero")
EPSILON_TIMINGS = ("per_step", "per_trial")
ENTRANCE_ORDERS = ("thesis", "model")
ADDED_JOINT_VALUES = ("learned", "initial")
TRACES = ("accumulating", "replacing")


def start_return(start_distance_mm: float, gamma: float) -> float:
    """``Q0 = -d0 / (1 - γ)``: the discounted return of staying at the starting distance ``d0`` (mm) for ever.

    Parameters
    ----------
    start_distance_mm : float
        ``d0 = ||s* - s_0||``, mm (> 0).
    gamma : float
        Discount rate, in [0, 1).

    Returns
    -------
    float
        The initial action value, mm of accumulated (discounted) reward.
    """
    if not start_distance_mm > 0 or not 0.0 <= gamma < 1.0:
        raise ValueError(f"start_distance_mm must be > 0 and gamma in [0, 1), got {start_distance_mm} and {gamma}")
    return -float(start_distance_mm) / (1.0 - float(gamma))


@dataclass(frozen=True)
class AdaptationSettings:
    """Every open choice of the adaptation experiment (see ``environment_docs/rl_adaptation_task.md``).

    Parameters
    ----------
    initial_value : {"start_return", "zero"} or float
        ``Q0`` of every action value: ``"start_return"`` is ``-d0 / (1 - γ)`` (:func:`start_return`), ``"zero"`` is
        0, a number is taken as it is (mm).
    epsilon_timing : {"per_step", "per_trial"}
        When Dynamic_AS applies eq. 4.1: after every SARSA update, from the change it made to the updated pair's
        value, or once per trial, from the change of the first pair's value.
    epsilon_scale_mm : "start_distance" or float
        Unit of ``|Q_{t+1} - Q_t|`` in eq. 4.2, mm: ``"start_distance"`` is ``d0``; 1000 is metres; 1 is mm.
    epsilon_floor_share : float
        Dynamic_AS keeps ε at or above this share of the summed MoC of its action space (0.1: Static_AS's ε once
        all six joints are in); 0 is the thesis's rule as printed, which lets ε decay to nothing.
    plateau_window : int
        Trials the accumulated reward must have been static over before Dynamic_AS adds a joint.
    plateau_band_mm : float
        The ``±C`` band of that test, mm of accumulated reward.
    max_steps : int
        Actions per trial before a time-out (the end of a trial that does not reach the goal).
    tolerance_mm : float
        Distance at which the goal counts as reached (the other end of a trial).
    stable_trials : int
        Convergence: the greedy policy reached the goal after this many trials in a row.
    entrance_order : {"thesis", "model"}
        Order in which Dynamic_AS adds joints: highest ``mu = 1 - MoC`` first with the MoC of thesis Table 2
        (J2, J5, J3) or with the MoC of the regenerated skill model.
    added_joint_value : {"learned", "initial"}
        Where the action values of a joint Dynamic_AS adds start: at what was learned so far (in every state at
        least the greedy value) or at ``Q0``.
    trace : {"accumulating", "replacing"}
        Eligibility traces of both algorithms (eq. 2.12 is accumulating).
    common_random_numbers : bool
        Run r of both algorithms draws from the same random stream (the seed leaves the algorithm out).
    """

    initial_value: str | float = "start_return"
    epsilon_timing: str = "per_step"
    epsilon_scale_mm: str | float = "start_distance"
    epsilon_floor_share: float = 0.1
    plateau_window: int = int(THESIS_PARAMETERS["C"])
    plateau_band_mm: float = THESIS_PARAMETERS["C"]
    max_steps: int = 200
    tolerance_mm: float = 10.0
    stable_trials: int = 10
    entrance_order: str = "thesis"
    added_joint_value: str = "learned"
    trace: str = "accumulating"
    common_random_numbers: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.initial_value, str) and self.initial_value not in INITIAL_VALUES:
            raise ValueError(f"initial_value must be one of {INITIAL_VALUES} or a number, got {self.initial_value!r}")
        if not isinstance(self.initial_value, str) and not np.isfinite(float(self.initial_value)):
            raise ValueError(f"initial_value must be finite, got {self.initial_value}")
        scale = self.epsilon_scale_mm
        if (isinstance(scale, str) and scale != "start_distance") or (not isinstance(scale, str) and not scale > 0):
            raise ValueError(f"epsilon_scale_mm must be 'start_distance' or a number > 0, got {scale!r}")
        for name, value, allowed in (("epsilon_timing", self.epsilon_timing, EPSILON_TIMINGS),
                                     ("entrance_order", self.entrance_order, ENTRANCE_ORDERS),
                                     ("added_joint_value", self.added_joint_value, ADDED_JOINT_VALUES),
                                     ("trace", self.trace, TRACES)):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
        if not 0.0 <= self.epsilon_floor_share < 0.5:
            raise ValueError(f"epsilon_floor_share must be in [0, 0.5), got {self.epsilon_floor_share}")
        if min(int(self.plateau_window), int(self.max_steps), int(self.stable_trials)) < 1:
            raise ValueError("plateau_window, max_steps and stable_trials must be >= 1")
        if not (self.plateau_band_mm >= 0 and self.tolerance_mm > 0):
            raise ValueError(f"plateau_band_mm must be >= 0 and tolerance_mm > 0, got {self.plateau_band_mm} "
                             f"and {self.tolerance_mm}")

    def initial_value_mm(self, start_distance_mm: float, gamma: float) -> float:
        """``Q0`` for a goal whose unadapted grasp point is ``start_distance_mm`` away, with discount ``gamma``."""
        if self.initial_value == "start_return":
            return start_return(start_distance_mm, gamma)
        return 0.0 if self.initial_value == "zero" else float(self.initial_value)

    def epsilon_unit_mm(self, start_distance_mm: float) -> float:
        """Unit of the value change in eq. 4.2 for a goal ``start_distance_mm`` away, mm."""
        return float(start_distance_mm) if self.epsilon_scale_mm == "start_distance" else float(self.epsilon_scale_mm)

    def as_dict(self) -> dict[str, object]:
        """The fields as a plain dict (for tables and cache keys)."""
        return asdict(self)

    def changes_from(self, other: AdaptationSettings) -> dict[str, object]:
        """The fields whose value differs from ``other``'s, with this object's values."""
        mine, theirs = self.as_dict(), other.as_dict()
        return {k: v for k, v in mine.items() if theirs[k] != v}


DEFAULT_SETTINGS = AdaptationSettings()
"""The kit's reading of the thesis (every field's reasons in ``environment_docs/rl_adaptation_task.md``)."""

SETTINGS_VARIANTS: dict[str, AdaptationSettings] = {
    "default": DEFAULT_SETTINGS,
    "previous": AdaptationSettings(initial_value="zero", epsilon_timing="per_trial", epsilon_scale_mm=1000.0,
                                   epsilon_floor_share=0.0, max_steps=50, entrance_order="model",
                                   added_joint_value="initial", trace="replacing"),
    "zero Q0": replace(DEFAULT_SETTINGS, initial_value="zero"),
    "epsilon per trial": replace(DEFAULT_SETTINGS, epsilon_timing="per_trial"),
    "epsilon on mm": replace(DEFAULT_SETTINGS, epsilon_scale_mm=1.0),
    "no epsilon floor": replace(DEFAULT_SETTINGS, epsilon_floor_share=0.0),
    "added joint at Q0": replace(DEFAULT_SETTINGS, added_joint_value="initial"),
    "C as band": replace(DEFAULT_SETTINGS, plateau_window=20),
    "C as window": replace(DEFAULT_SETTINGS, plateau_band_mm=1500.0),
    "trials of 50 actions": replace(DEFAULT_SETTINGS, max_steps=50),
    "one greedy success": replace(DEFAULT_SETTINGS, stable_trials=1),
    "model order": replace(DEFAULT_SETTINGS, entrance_order="model"),
    "replacing traces": replace(DEFAULT_SETTINGS, trace="replacing"),
    "common random numbers": replace(DEFAULT_SETTINGS, common_random_numbers=True),
}
"""The default reading, the kit's previous one and one variant per open choice (each differs from the default in
one field; ``"previous"`` is the reading the kit had before, in eight)."""

DYNAMIC_ONLY_FIELDS = ("epsilon_timing", "epsilon_scale_mm", "epsilon_floor_share", "plateau_window",
                       "plateau_band_mm", "entrance_order", "added_joint_value")
"""Fields only Dynamic_AS reads: a variant that changes nothing else gives Static_AS the default's trials."""
