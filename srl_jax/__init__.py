"""srl_jax: moment-minimising motion planning for wearable supernumerary robotic limbs.

The public API (see README.md). Importing this package does nothing else: no XLA flags, no
global JAX config changes, no output.
"""

from srl_jax.app.experiments import episode_metrics, optimum, paper_study, simulate
from srl_jax.app.sweep_spec import SweepSpec, load_sweep
from srl_jax.app.sweeps import run_sweep, sweep
from srl_jax.control.api import OfflinePlan, nominal_from_samples, nominal_window, plan_offline
from srl_jax.control.layer import init_layer, layer_step
from srl_jax.control.rollout import Summary, episode, rollout, summarize
from srl_jax.core.checks import InputError, InputTypeError, LimitsWarning, SuspiciousValueWarning
from srl_jax.core.types import (
    LayerState,
    LoadSchedule,
    Nominal,
    PlannerConfig,
    PlannerParams,
    PointLoads,
    Result,
    Scenario,
    StepInfo,
    System,
)
from srl_jax.io.figures import plot, plot_sweep
from srl_jax.io.report import objective_report
from srl_jax.io.results import open_results, population_summary, result_dataset, study_dataset
from srl_jax.physics.backend import force, moment, moment_norm
from srl_jax.physics.dynamics import force_at_t10, moment_about_t10
from srl_jax.physics.kinematics import com_acceleration, com_position, com_velocity
from srl_jax.physics.loads import loads_at
from srl_jax.physics.mjcf import to_mjcf
from srl_jax.physics.trunk import TrunkSchedule, TrunkState, trunk_at, trunk_motion
from srl_jax.setup.build import Built, build, build_loads, build_planner, build_system, build_trunk
from srl_jax.setup.config import Config, ConfigError, load_config, parse_config, replace
from srl_jax.task.objective import Objective, objective_series, objective_terms
from srl_jax.task.step import StepProblem, score_candidates, step_problem
from srl_jax.task.task import Task, make_task

__version__ = "0.1.0"

__all__ = [
    "Built",
    "Config",
    "ConfigError",
    "InputError",
    "InputTypeError",
    "LayerState",
    "LoadSchedule",
    "Nominal",
    "Objective",
    "OfflinePlan",
    "PlannerConfig",
    "PlannerParams",
    "PointLoads",
    "Result",
    "Scenario",
    "Summary",
    "StepInfo",
    "StepProblem",
    "LimitsWarning",
    "SuspiciousValueWarning",
    "SweepSpec",
    "System",
    "Task",
    "TrunkSchedule",
    "TrunkState",
    "build",
    "build_loads",
    "build_planner",
    "build_system",
    "build_trunk",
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
    "loads_at",
    "make_task",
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
    "trunk_at",
    "trunk_motion",
]
