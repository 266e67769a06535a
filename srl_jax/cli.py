"""The ``srl-jax`` command line (an edge: arguments, files, exit codes).

Exit codes: 0 success; 2 anything the user got wrong (an input, an option, an output path),
with one line on stderr, found before any work starts where it can be; 1 a failure while
running; 130 interrupted (Ctrl-C), with one line saying how far it got.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from srl_jax.app import experiments
from srl_jax.app.experiments import with_compensating
from srl_jax.app.processes import join
from srl_jax.app.sweep_spec import load_sweep
from srl_jax.app.sweeps import run_sweep
from srl_jax.core.checks import InputError
from srl_jax.io import files
from srl_jax.io.figures import load_events, plot_sweep, trunk_line
from srl_jax.io.render import render_episode_gif, render_fig1
from srl_jax.io.report import (
    balance_metrics,
    format_summary,
    objective_report,
    summary_table,
    write_paper_outputs,
)
from srl_jax.io.results import format_population, population_summary
from srl_jax.setup.build import build_loads, build_system, build_trunk
from srl_jax.setup.config import load_config
from srl_jax.setup.models import torque_report

__all__ = ["main"]

DEFAULT_CONFIG = "configs/paper.yaml"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _int_at_least(minimum: int):
    """An argparse type: an integer >= minimum, refused with the value and the range."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"value {text!r} is not allowed; allowed: an integer >= {minimum}"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"value {value} is not allowed; allowed: >= {minimum}")
        return value

    return parse


_positive_int, _non_negative_int = _int_at_least(1), _int_at_least(0)


def _output_dir(path: str, option: str = "--out") -> Path:
    """The output folder, created now: a bad path fails before any work starts."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {path}: is a file; allowed: a folder (created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"{option} {path}: cannot be created: {error.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: is not writable; allowed: a folder you can write")
    return out


def _precision(args):
    """Apply --device and --precision; the dtype to compute in.

    The CLI's edge: global JAX settings live only here. The dtype is passed on explicitly,
    so ``--precision float32`` computes in float32 even where 64-bit JAX is already on.
    """
    import jax

    device = getattr(args, "device", "auto")
    if device != "auto":
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[device])
        try:
            jax.devices()
        except Exception:  # noqa: BLE001 - JAX raises several kinds here
            raise InputError(
                f"--device {device}: no such device is available to JAX here; "
                "allowed: auto, or a platform this machine has"
            ) from None
    if args.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    return jax.numpy.dtype(args.precision)


def _cmd_paper(args) -> int:

    config = load_config(args.config)
    out = _output_dir(args.out)
    dtype = _precision(args)
    start = time.perf_counter()
    study = experiments.paper_study(config, seed=args.seed, progress=not args.quiet, dtype=dtype)
    paths = write_paper_outputs(study, config, out)
    summary = summary_table(study, config)
    pct = 10.0 if 10.0 in study["mass_percent_bm"] else study["mass_percent_bm"][0]
    print(format_summary(summary, pct))
    print(
        f"wrote {', '.join(str(p) for p in paths.values())} in {time.perf_counter() - start:.1f} s"
    )
    return 0


def _cmd_simulate(args) -> int:

    config = load_config(args.config)
    dtype = _precision(args)
    result = experiments.simulate(
        config, args.case, seed=args.seed, dtype=dtype, compensating=args.compensating
    )
    _report_episode(
        f"case {args.case}{_subset_label(args)}",
        result,
        experiments.for_case(with_compensating(config, args.compensating), args.case),
    )
    return 0


def _limb_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(
            f"value {text!r} is not allowed; allowed: limb names separated by commas, e.g. 1,3"
        )
    return names


def _subset_label(args) -> str:
    return (
        "" if args.compensating is None else f", limbs {'+'.join(args.compensating)} compensating"
    )


def _margin_threshold(config) -> float:
    balance = None if config is None else config.wearer.balance
    return 0.05 if balance is None else balance.margin_threshold_m


def _report_episode(label: str, result, config=None) -> None:
    import math

    import jax
    import numpy as np

    norm = np.asarray(result.moment_norm)
    dev = np.abs(np.asarray(result.theta - result.theta_nominal))
    print(
        f"{label}: max |M| {norm.max():.3f} N m, mean |M| {norm.mean():.3f} N m, "
        f"largest deviation {math.degrees(dev.max()):.3f} deg, "
        f"fallback steps {int(np.asarray(result.fallback).sum())}"
    )
    if config is not None and (config.payloads or config.contacts):
        instants, spans = load_events(config)
        events = [f"{label} at {t:g} s" for t, label in instants]
        events += [f"{label} from {a:g} to {b:g} s" for a, b, label in spans]
        print(f"  loads: {'; '.join(events)}")
    if config is not None and config.wearer.motion is not None:
        print(f"  {trunk_line(config, result)}")
    balance = balance_metrics(result, _margin_threshold(config))
    if balance is not None:
        print(
            f"  balance: centre of mass from the support's centre max "
            f"{balance['max_com_support_m']:.3f} m; margin of stability min "
            f"{balance['min_margin_m']:.3f} m, {balance['time_below_margin_s']:.2f} s below "
            f"{_margin_threshold(config):g} m; |moment at L5/S1| (wearer and robot) max "
            f"{balance['max_lumbar_total_nm']:.1f}, mean {balance['mean_lumbar_total_nm']:.1f} N m"
        )
    report = objective_report(config, result) if config is not None else {}
    if report:
        terms = ", ".join(f"{k} {v:.4g}" for k, v in report.items() if k != "objective")
        print(f"  objective (mean) {report['objective']:.4f} N m: {terms}")
    if config is not None and config.backend == "mjx":
        with jax.enable_x64(np.asarray(result.theta).dtype == np.float64):
            dtype = np.asarray(result.theta).dtype
            loads = build_loads(config, dtype=dtype)
            trunk = build_trunk(config, dtype=dtype)
            rows = torque_report(build_system(config, dtype=dtype), result, loads, trunk)
        if rows:
            top = rows[0]
            print(
                f"  largest joint force against its actuator limit: {top['joint']} "
                f"{top['max']:.3g} of {top['limit']:.3g} ({100 * top['share']:.0f} %)"
            )


def _cmd_optimum(args) -> int:

    config = load_config(args.config)
    dtype = _precision(args)
    start = time.perf_counter()
    best = experiments.optimum(
        config,
        args.case,
        objective=args.objective,
        seed=args.seed,
        compensating=args.compensating,
        progress=not args.quiet,
    )
    label = f"case {args.case}{_subset_label(args)}"
    what = "|M|" if config.objective is None else "objective"
    chosen = with_compensating(config, args.compensating)
    _report_episode(f"{label}, offline optimum ({args.objective} {what})", best, chosen)
    _report_episode(
        f"{label}, online layer (seed {args.seed})",
        experiments.simulate(
            config, args.case, seed=args.seed, dtype=dtype, compensating=args.compensating
        ),
        chosen,
    )
    print(f"in {time.perf_counter() - start:.1f} s")
    return 0


def _cmd_sweep(args) -> int:
    import xarray as xr

    spec, config = load_sweep(args.spec)
    if args.chunk_size is not None:
        spec = spec.model_copy(update={"chunk_size": args.chunk_size})
    if args.batch is not None:
        spec = spec.model_copy(update={"batch": args.batch})
    out = _output_dir(args.out)

    start = time.perf_counter()
    process, processes = join(args.coordinator, args.num_processes, args.process_id)
    dtype = _precision(args)
    try:
        path = run_sweep(spec, config, out, progress=not args.quiet, dtype=dtype)
    except KeyboardInterrupt:
        done = len(list((out / "chunks").glob("chunk_*.nc")))
        total = -(-spec.n_episodes // spec.chunk_size)
        raise _SweepInterruptedError(
            f"interrupted: {done} of {total} chunks are written in {out / 'chunks'}; "
            "run the same command again to resume"
        ) from None
    if process != 0:
        print(f"process {process} of {processes}: its chunks are written; process 0 merged them")
        return 0
    ds = xr.load_dataset(path, engine="h5netcdf")
    figures, skipped = plot_sweep(ds, out)
    print(
        f"{ds.sizes['episode']} episodes; reduction of max |M|: mean "
        f"{float(ds.reduction_max_percent.mean()):.2f} %, of mean |M|: mean "
        f"{float(ds.reduction_mean_percent.mean()):.2f} %; steps outside the band: "
        f"{int(ds.steps_outside_band.sum())}"
    )
    if "subject" in ds:
        import json

        population = population_summary(ds, by="case" if "case" in ds else None)
        print(format_population(population))
        files.write_atomic(
            out / "population.json",
            lambda p: p.write_text(json.dumps(population, indent=2, allow_nan=False) + "\n"),
        )
    for line in skipped:
        print(f"figures: {line}")
    print(
        f"wrote {path} and {len(figures)} figures in {out} in {time.perf_counter() - start:.1f} s"
    )
    return 0


def _cmd_render(args) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

    config = load_config(args.config)
    out = _output_dir(args.out)
    if args.episode is not None and args.episode not in config.cases:
        raise InputError(
            f"--episode {args.episode}: not a case of {config.source}; allowed: "
            f"{sorted(config.cases)}"
        )
    written = [render_fig1(config, out, width=args.width, height=args.height)]
    if args.episode is not None:
        result = experiments.simulate(config, args.episode, seed=args.seed)
        written.append(render_episode_gif(config, result, out))
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _config_option(parser) -> None:
    parser.add_argument(
        "--config", default=DEFAULT_CONFIG, help=f"YAML config (default: {DEFAULT_CONFIG})"
    )


def _seed_option(parser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="PRNG seed (default: 0)")


def _compensating_option(parser) -> None:
    parser.add_argument(
        "--compensating",
        type=_limb_list,
        default=None,
        metavar="NAMES",
        help="only these limbs compensate, names separated by commas, e.g. 1,3 (the others "
        "keep their nominal motion; default: the config's compensating limbs)",
    )


def _compute_options(parser, precision: str = "float32") -> None:
    parser.add_argument(
        "--precision",
        choices=("float32", "float64"),
        default=precision,
        help=f"floating point precision (default: {precision}"
        + (
            ": figures that hold on every CPU, where float32's compensated max moves by "
            "tenths of a percent between instruction sets)"
            if precision == "float64"
            else ")"
        ),
    )
    parser.add_argument(
        "--device",
        choices=("auto", "cpu", "gpu"),
        default="auto",
        help="where JAX computes (default: auto, JAX's default platform, all its local devices)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``srl-jax``."""
    parser = _Parser(
        prog="srl-jax",
        description="Moment-minimising motion planning for wearable robotic limbs (srl_jax). "
        "Exit codes: 0 success, 1 failure while running, 2 bad input (an option, a value, an "
        "output path; one line on stderr, before any work), 130 interrupted (Ctrl-C).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p):
        # The commands that print an episode's figures compute in float64 by default: those
        # figures are then the same on every CPU (README, "Reproducibility").
        _config_option(p)
        _seed_option(p)
        _compute_options(p, precision="float64")

    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's simulation (Fig. 2)",
        description="Run the config's cases over the limb-mass sweep and "
        "write summary.json, timeseries.nc and the Fig. 2 PNGs.",
    )
    common(paper)
    paper.add_argument("--out", default="out/paper", help="output folder (default: out/paper)")
    paper.add_argument("--quiet", action="store_true", help="no progress bar")
    paper.set_defaults(run=_cmd_paper)

    simulate = sub.add_parser(
        "simulate",
        help="one episode of a named case",
        description="Simulate one case of the config and print its max and mean |M|.",
    )
    common(simulate)
    simulate.add_argument(
        "--case",
        default="2-1",
        help="a case label of the config: a key of its cases: mapping (configs/paper.yaml: "
        "1-1, 1-2, 2-1, 2-2; a wrong label lists the config's own) (default: 2-1)",
    )
    _compensating_option(simulate)
    simulate.set_defaults(run=_cmd_simulate)

    opt = sub.add_parser(
        "optimum",
        help="the offline optimum of one case",
        description="Optimise the whole episode's accelerations at once "
        "(the reference the online layer is measured against).",
    )
    common(opt)
    opt.add_argument(
        "--case",
        default="2-1",
        help="a case label of the config: a key of its cases: mapping (configs/paper.yaml: "
        "1-1, 1-2, 2-1, 2-2; a wrong label lists the config's own) (default: 2-1)",
    )
    opt.add_argument(
        "--objective",
        choices=("mean", "max"),
        default="mean",
        help="minimise mean |M| or a smooth max of |M| (default: mean)",
    )
    _compensating_option(opt)
    opt.add_argument("--quiet", action="store_true", help="no progress bar")
    opt.set_defaults(run=_cmd_optimum)

    sw = sub.add_parser(
        "sweep",
        help="a batched sweep of initial states and parameters",
        description="Run (or resume) the sweep a spec describes: chunks "
        "sharded over all local devices, each written atomically; a killed "
        "sweep started again with the same command continues.",
    )
    sw.add_argument("spec", help="sweep spec YAML (see configs/sweeps/)")
    sw.add_argument("--out", required=True, help="output folder (resumed if it holds this sweep)")
    sw.add_argument(
        "--chunk-size",
        type=_positive_int,
        default=None,
        help="episodes per chunk (default: the spec's; a folder being resumed keeps its own)",
    )
    sw.add_argument(
        "--batch",
        type=_positive_int,
        default=None,
        help="episodes vmapped at once on a device (default: the spec's; large on a GPU)",
    )
    _compute_options(sw)
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        default=None,
        help="run as one of several processes (jax.distributed): the address of process 0; "
        "with --num-processes and --process-id. Under srun or mpirun none are needed: they "
        "are read from the environment (docs/scaling.md)",
    )
    sw.add_argument(
        "--num-processes", type=_positive_int, default=None, help="processes of the job"
    )
    sw.add_argument(
        "--process-id",
        type=_non_negative_int,
        default=None,
        help="this process's id, 0..N-1 (0 merges the results)",
    )
    sw.set_defaults(run=_cmd_sweep)

    render = sub.add_parser(
        "render",
        help="draw the paper's Fig. 1 (and an episode's GIF)",
        description="Render the neutral and the unbalanced posture "
        "offscreen with MuJoCo (MUJOCO_GL=egl unless set).",
    )
    _config_option(render)
    render.add_argument("--out", default="out/render", help="output folder")
    render.add_argument(
        "--episode", default=None, metavar="CASE", help="also write a GIF of this case's episode"
    )
    _seed_option(render)
    render.add_argument("--width", type=_positive_int, default=640, help="pixels (default: 640)")
    render.add_argument("--height", type=_positive_int, default=480, help="pixels (default: 480)")
    render.set_defaults(run=_cmd_render)
    return parser


class _SweepInterruptedError(Exception):
    """Ctrl-C, with what was done (the message)."""


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    return f"srl-jax: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``srl-jax``: the exit code (0, 1 failure, 2 bad input, 130 Ctrl-C)."""
    args = build_parser().parse_args(argv)

    formatwarning = warnings.formatwarning
    warnings.formatwarning = _one_line_warning
    try:
        return args.run(args)
    except InputError as error:  # anything the user got wrong, ConfigError among them
        print(f"srl-jax: error: {error}", file=sys.stderr)
        return 2
    except _SweepInterruptedError as message:
        print(f"srl-jax: {message}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("srl-jax: interrupted (nothing was written after the last message)", file=sys.stderr)
        return 130
    except Exception as error:  # noqa: BLE001 - one line for the user, never a traceback
        message = " ".join(str(error).split()) or type(error).__name__
        print(f"srl-jax: error: {type(error).__name__}: {message[:500]}", file=sys.stderr)
        return 1
    finally:
        warnings.formatwarning = formatwarning


if __name__ == "__main__":
    sys.exit(main())
