"""Reinforcement learning for robot skill adaptation (thesis 2.4.2-2.4.3, chapter 4) and its statistics (4.3.5).

* :mod:`~stgmm_lib.rl.kernel` - gradient-descent SARSA(lambda) with linear function approximation over tile-coded
  binary features (eqs. 2.11-2.14), accumulating or replacing traces, epsilon-greedy over an allowed subset of the
  actions, the adaptive epsilon of eqs. 4.1-4.2: plain loops compiled with numba (:mod:`~stgmm_lib.rl.jit`), shared
  by Mountain Car and the robot adaptation (:mod:`~stgmm_lib.rl.lattice`);
* :class:`SarsaLambda` - the kernel driven one step at a time, for environments written in Python;
* :class:`TileCoder` - tile coding (asymmetric offsets), dense grids or hashing;
* :func:`mountain_car_curve` - the learner on Mountain Car (Sutton and Barto's Figure 12.10 setup);
* :func:`run_static_as`, :func:`run_dynamic_as` - the two action-space strategies of the adaptation task;
* :class:`AdaptationSettings` - every choice of the experiment the thesis leaves open, the kit's reading
  (:data:`DEFAULT_SETTINGS`) and its variants (:data:`SETTINGS_VARIANTS`);
* :func:`run_experiment` - the experiment of thesis 4.3 (goals x algorithms x runs, validated in PyBullet);
* :func:`means_beside_thesis`, :func:`hypotheses_table` - trials beside Table B4.1 and hypotheses H1, H2;
* :func:`run_sensitivity`, :func:`sensitivity_table` - the trials under every variant, beside Table B4.1;
* :func:`pairing_summary`, :func:`pairing_test` - whether run r of the two algorithms are independent;
* :func:`analyse_rl_trials`, :func:`thesis_tables` - the ANOVA procedure of 4.3.5 and Tables B5.1-B8.2;
* :mod:`~stgmm_lib.rl.figures` - Figures 18 and 21, Mountain Car, an adapted reach and the adaptive ε (notebook 07).
"""

from __future__ import annotations

from .action_space import EPSILON_FLOOR, N_JOINTS, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from .adaptation import (
    ALGORITHMS,
    THESIS_PARAMETERS,
    AdaptationResult,
    AdaptationTask,
    adapted_trajectory,
    joint_label,
    run_dynamic_as,
    run_static_as,
)
from .comparison import (
    THESIS_NON_PRINCIPAL_GOALS,
    hypotheses_table,
    hypothesis_verdicts,
    mean_trials,
    means_beside_thesis,
)
from .experiment import (
    GOAL_ORDER,
    TRAJECTORY_DT_S,
    ExperimentSetup,
    ProcedureOutcome,
    flange_position,
    outcomes_table,
    procedure_arguments,
    procedure_seed,
    run_experiment,
    run_procedure,
    run_procedures,
    table_b4_1,
    trials_long_format,
)
from .figures import (
    figure_adapted_reach,
    figure_epsilon_per_trial,
    figure_learning_curves,
    figure_mountain_car,
    figure_trials_beside_thesis,
    trailing_mean,
)
from .jit import JIT_ENABLED, PLAIN_REASON, kernel_cache_dir
from .kernel import (
    EPSILON_FIXED,
    EPSILON_PER_STEP,
    EPSILON_PER_TRIAL,
    EpsilonRule,
    Learner,
    RandomStream,
    TileGrid,
    fixed_epsilon,
    new_learner,
)
from .lattice import DHChain, Lattice, TrialOutcome, rv2f_chain
from .mountain_car import POSITION_RANGE, VELOCITY_RANGE, MountainCar, mountain_car_curve, mountain_car_sweep
from .procedure import (
    ALGORITHM,
    FACTOR_LABELS,
    LEARNING_GOAL,
    REGENERATED_TRIALS_FILE,
    RLStatistics,
    analyse_rl_trials,
    find_interaction_goals,
    fit_trials_anova,
)
from .pairing import PairingTest, paired_differences, pairing_summary, pairing_test
from .reachability import (
    cartesian_non_principal,
    closest_approach,
    grouping_table,
    reachability_table,
    single_joint_reach,
    swapped_non_principal,
)
from .sarsa import TRACE_KINDS, SarsaLambda
from .sensitivity import SENSITIVITY_COLUMNS, THESIS_ROW, cell_label, closest_variant, run_sensitivity, sensitivity_table
from .settings import (
    DEFAULT_SETTINGS,
    DYNAMIC_ONLY_FIELDS,
    SETTINGS_VARIANTS,
    THESIS_TABLE_2_MOC,
    AdaptationSettings,
    start_return,
)
from .tables import ThesisTable, between_subjects_table, thesis_tables
from .tile_coding import TileCoder
from .trials_table import TRIALS_COLUMNS, read_trials_table, validate_trials_table

__all__ = [
    "JIT_ENABLED",
    "PLAIN_REASON",
    "kernel_cache_dir",
    "Learner",
    "new_learner",
    "RandomStream",
    "EpsilonRule",
    "fixed_epsilon",
    "EPSILON_FIXED",
    "EPSILON_PER_TRIAL",
    "EPSILON_PER_STEP",
    "TileGrid",
    "DHChain",
    "rv2f_chain",
    "Lattice",
    "TrialOutcome",
    "SarsaLambda",
    "TRACE_KINDS",
    "TileCoder",
    "JointActions",
    "expansion_order",
    "PlateauDetector",
    "AdaptiveEpsilon",
    "N_JOINTS",
    "EPSILON_FLOOR",
    "MountainCar",
    "mountain_car_curve",
    "mountain_car_sweep",
    "POSITION_RANGE",
    "VELOCITY_RANGE",
    "AdaptationTask",
    "AdaptationResult",
    "ALGORITHMS",
    "THESIS_PARAMETERS",
    "adapted_trajectory",
    "run_static_as",
    "run_dynamic_as",
    "joint_label",
    "TRAJECTORY_DT_S",
    "GOAL_ORDER",
    "ExperimentSetup",
    "ProcedureOutcome",
    "procedure_seed",
    "procedure_arguments",
    "run_procedure",
    "run_procedures",
    "outcomes_table",
    "run_experiment",
    "table_b4_1",
    "trials_long_format",
    "flange_position",
    "closest_approach",
    "reachability_table",
    "single_joint_reach",
    "swapped_non_principal",
    "cartesian_non_principal",
    "grouping_table",
    "AdaptationSettings",
    "DEFAULT_SETTINGS",
    "SETTINGS_VARIANTS",
    "DYNAMIC_ONLY_FIELDS",
    "THESIS_TABLE_2_MOC",
    "start_return",
    "SENSITIVITY_COLUMNS",
    "THESIS_ROW",
    "cell_label",
    "run_sensitivity",
    "sensitivity_table",
    "closest_variant",
    "PairingTest",
    "paired_differences",
    "pairing_summary",
    "pairing_test",
    "THESIS_NON_PRINCIPAL_GOALS",
    "mean_trials",
    "means_beside_thesis",
    "hypotheses_table",
    "hypothesis_verdicts",
    "TRIALS_COLUMNS",
    "validate_trials_table",
    "read_trials_table",
    "ALGORITHM",
    "LEARNING_GOAL",
    "REGENERATED_TRIALS_FILE",
    "FACTOR_LABELS",
    "RLStatistics",
    "fit_trials_anova",
    "find_interaction_goals",
    "analyse_rl_trials",
    "ThesisTable",
    "between_subjects_table",
    "thesis_tables",
    "figure_mountain_car",
    "figure_trials_beside_thesis",
    "figure_learning_curves",
    "figure_adapted_reach",
    "figure_epsilon_per_trial",
    "trailing_mean",
]
