"""srl_jax: moment-minimising motion planning for wearable supernumerary robotic limbs.

The public API (see README.md). Importing this package does nothing else: no XLA flags, no
global JAX config changes, no output.
"""

from srl_jax.api import OfflinePlan, nominal_from_samples, nominal_window, plan_offline
from srl_jax.checks import InputError, InputTypeError, SuspiciousValueWarning
from srl_jax.config import Config, ConfigError, load_config, parse_config, replace
from srl_jax.dynamics import force, force_at_t10, moment, moment_about_t10, moment_norm
from srl_jax.experiments import episode_metrics, optimum, paper_study, simulate
from srl_jax.figures import plot, plot_sweep
from srl_jax.kinematics import com_acceleration, com_position, com_velocity
from srl_jax.layer import (
    LayerState,
    Nominal,
    StepInfo,
    StepProblem,
    init_layer,
    layer_step,
    score_candidates,
    step_problem,
)
from srl_jax.mjcf import to_mjcf
from srl_jax.objective import Objective, objective_report, objective_series, objective_terms
from srl_jax.results import open_results, population_summary, result_dataset, study_dataset
from srl_jax.rollout import Result, Scenario, Summary, episode, rollout, summarize
from srl_jax.sweeps import SweepSpec, load_sweep, run_sweep, sweep
from srl_jax.system import PlannerConfig, PlannerParams, System, build_planner, build_system

__version__ = "0.1.0"

__all__ = [
    "Config",
    "ConfigError",
    "InputError",
    "InputTypeError",
    "LayerState",
    "Nominal",
    "Objective",
    "OfflinePlan",
    "PlannerConfig",
    "PlannerParams",
    "Result",
    "Scenario",
    "Summary",
    "StepInfo",
    "StepProblem",
    "SuspiciousValueWarning",
    "SweepSpec",
    "System",
    "build_planner",
    "build_system",
    "com_acceleration",
    "com_position",
    "com_velocity",
    "episode",
    "episode_metrics",
    "force",
    "force_at_t10",
    "init_layer",
    "layer_step",
    "load_config",
    "load_sweep",
    "moment",
    "moment_about_t10",
    "moment_norm",
    "nominal_from_samples",
    "nominal_window",
    "objective_report",
    "objective_series",
    "objective_terms",
    "open_results",
    "optimum",
    "paper_study",
    "parse_config",
    "plan_offline",
    "plot",
    "plot_sweep",
    "population_summary",
    "replace",
    "result_dataset",
    "rollout",
    "run_sweep",
    "score_candidates",
    "simulate",
    "step_problem",
    "study_dataset",
    "summarize",
    "sweep",
    "to_mjcf",
]
