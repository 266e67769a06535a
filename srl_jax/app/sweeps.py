"""Batched sweeps: many episodes over initial states and system parameters (the run).

The spec and its checks are :mod:`srl_jax.app.sweep_spec`; each episode's inputs,
:mod:`srl_jax.app.sweep_inputs`; this module runs the chunks, writes and merges them.

A sweep spec (YAML, validated like a config) names a base config and the axes to vary:

* ``theta0_deg.<limb>``, ``omega0_deg_s.<limb>``: a compensating limb's initial angle/rate;
* ``mass_percent_bm`` (every limb), ``com_fraction`` (every limb), ``alpha_max_deg_s2``,
  ``delta_max_deg``, ``body_percentile`` (5, 50, 95) and ``seed``;
* ``compensating``: which limbs compensate, ``values: [["1", "3"], ["1", "3", "4"]]``
  (the others keep their nominal motion); the results label each set ``"1+3"``;
* ``case``: which of the config's cases gives the initial state, ``values: ["1-1", "2-1"]``;
* ``subject``: the wearer, a man of the ANSUR II survey (``population: ansur2_male``: drawn
  at random, or every one of the 4,082 in a grid; ``count: 1000``: that many distinct men
  drawn with the spec's seed; or ``values``: their rows). Each
  episode's body (mass, stature, reach, mounts, T10) is his; the results add his
  ``body_mass_kg`` and ``stature_m``.

``mode: grid`` takes every combination of the axes' ``values``; ``mode: random`` draws
``episodes`` episodes, each axis uniformly in ``[low, high]`` (or from its ``values``).
Axes not named keep the base case's value (``base_case``) or the base config's.

Every episode runs with the layer on and is compared with its uncompensated twin (the
same start without compensation, computed in the episode's own scan,
``Result.moment_norm_off``). Episode i's draws and PRNG key depend on (seed, i) only, so
results do not depend on the chunk size or the number of processes (nor, but for rare
last-bit differences, on the number of devices: docs/scaling.md). The sweep
runs as chunks: one compiled function
vmapped over a chunk, each chunk sharded over all local devices along a 1-D mesh
(``jax.sharding.NamedSharding``), each chunk's results written atomically as its own netCDF
file, so host and device memory stay bounded and a killed sweep resumes where it stopped.
As one of several processes (:mod:`srl_jax.app.processes`, ``jax.distributed``), each process
runs its share of the chunks and process 0 merges them (docs/scaling.md).
"""

from __future__ import annotations

import functools
import json
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pydantic

from srl_jax.app.processes import allgather, barrier
from srl_jax.app.sweep_inputs import episode_columns, episode_inputs, episode_keys, subset_label
from srl_jax.app.sweep_spec import SweepSpec, check_axes
from srl_jax.control.rollout import evaluate_plan, rollout, summarize
from srl_jax.core.checks import InputError, check_dtype
from srl_jax.core.types import PlannerConfig
from srl_jax.io import files
from srl_jax.io.results import describe_sweep
from srl_jax.physics.backend import backend_of
from srl_jax.setup.config import (
    Config,
    ConfigError,
    format_validation_error,
    validated,
)
from srl_jax.task.objective import objective_series

__all__ = ["run_sweep", "sweep", "sweep_chunk"]


# --- episode parameters --------------------------------------------------------------


# --- the compiled chunk -------------------------------------------------------------------


def _summary(config: PlannerConfig, with_series: bool, system, params, scenario, key):
    on = rollout(config, system, params, scenario, key)
    # The uncompensated twin from the same scan (dev0 + v0 t, no cumulative sum; a
    # cumulative sum here rounded differently on 1 and 2 devices).
    off = on._replace(moment_norm=on.moment_norm_off)
    s = summarize(on, off, config.compensating, params.delta_max)
    out = dict(
        max_moment_nm=s.max_moment,
        mean_moment_nm=s.mean_moment,
        max_moment_off_nm=s.max_moment_off,
        mean_moment_off_nm=s.mean_moment_off,
        max_deviation_deg=jnp.rad2deg(jnp.max(s.max_deviation)),
        steps_outside_band=s.steps_outside_band,
        fallback_steps=s.fallback_steps,
    )
    if config.objective:  # the objective's mean over the episode, with and without
        twin = evaluate_plan(config, system, params, scenario)
        out["mean_objective"] = jnp.mean(objective_series(config, system, params, on))
        out["mean_objective_off"] = jnp.mean(objective_series(config, system, params, twin))
    if with_series:
        out["moment_norm"] = on.moment_norm
        out["moment_norm_off"] = on.moment_norm_off
    return out


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def sweep_chunk(
    config: PlannerConfig, with_series: bool, batch: int, system, params, scenario, keys
):
    """Per-episode summaries of episodes (leading axis of every input, a multiple of batch).

    The episodes are vmapped ``batch`` at a time (``lax.map`` with ``batch_size``), so every
    episode is computed by the same compiled code whatever the chunk's size: results do not
    change with the chunk size, to the bit.
    """
    if backend_of(system).shared_model:  # one model for every episode: closed over, not mapped
        summary = functools.partial(_summary, config, with_series, system)
        return jax.lax.map(lambda xs: summary(*xs), (params, scenario, keys), batch_size=batch)
    summary = functools.partial(_summary, config, with_series)
    return jax.lax.map(lambda xs: summary(*xs), (system, params, scenario, keys), batch_size=batch)


def _shard(tree, mesh):
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("episodes"))
    return jax.device_put(tree, sharding)


def _pad(tree, size: int):
    def pad(x):
        extra = size - x.shape[0]
        return x if extra == 0 else jnp.concatenate([x, jnp.repeat(x[-1:], extra, 0)])

    return jax.tree.map(pad, tree)


def _chunk_results(spec, config, index: np.ndarray, devices, dtype) -> dict[str, np.ndarray]:
    columns = episode_columns(spec, config, index)
    if "compensating" not in columns:
        return {**columns, **_run_episodes(spec, config, columns, index, devices, dtype)}
    # Each set of compensating limbs is its own compiled planner: run the episodes of each
    # set together and put their rows back in episode order.
    labels, out = columns["compensating"], {}
    numeric = {k: v for k, v in columns.items() if k != "compensating"}
    for subset in spec.axes["compensating"].values:
        rows = np.flatnonzero(labels == subset_label(subset))
        if rows.size == 0:
            continue
        part = _run_episodes(
            spec,
            config.replace(compensating=list(subset)),
            {k: v[rows] for k, v in numeric.items()},
            index[rows],
            devices,
            dtype,
        )
        for k, v in part.items():
            out.setdefault(k, np.zeros((len(index), *v.shape[1:]), v.dtype))[rows] = v
    return {**columns, **out}


def _run_episodes(spec, config, columns, index, devices, dtype) -> dict[str, np.ndarray]:
    """The compiled sweep of the episodes ``index`` (one set of compensating limbs).

    The episodes go through in groups of ``batch`` per device: every device runs exactly
    one batch per call, the same compiled program whatever the chunk size and the number
    of devices (a loop of one trip or of several compiles differently, and the bits of a
    decision on the band's edge could differ).
    """
    static, system, params, scenario, seeds = episode_inputs(
        spec, config, columns, len(index), dtype
    )
    keys = episode_keys(spec.seed, np.asarray(seeds, np.uint32), np.asarray(index, np.uint32))
    shared = backend_of(system).shared_model  # one model for every episode: replicated
    run, mesh = _per_batch(static, spec.time_series, spec.batch, tuple(devices), shared)
    group = spec.batch * len(devices)
    padded = -(-len(index) // group) * group
    batched = _pad((params, scenario, keys) if shared else (system, params, scenario, keys), padded)
    whole = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
    model = jax.device_put(system, whole) if shared else None
    outs = []
    for start in range(0, padded, group):
        piece = _shard(jax.tree.map(lambda x, s=start: x[s : s + group], batched), mesh)
        outs.append(jax.device_get(run(model, *piece) if shared else run(*piece)))
    return {k: np.concatenate([o[k] for o in outs])[: len(index)] for k in outs[0]}


@functools.lru_cache(maxsize=64)
def _per_batch(static: PlannerConfig, with_series: bool, batch: int, devices: tuple, shared: bool):
    """jit(shard_map(sweep_chunk)) over the devices' mesh, ``batch`` episodes per device."""
    mesh = jax.sharding.Mesh(np.asarray(devices), ("episodes",))
    part, whole = jax.sharding.PartitionSpec("episodes"), jax.sharding.PartitionSpec()
    body = functools.partial(sweep_chunk, static, with_series, batch)
    specs = (whole, part, part, part) if shared else (part,) * 4  # system, params, scenario, keys
    run = jax.shard_map(body, mesh=mesh, in_specs=specs, out_specs=part, check_vma=False)
    return jax.jit(run), mesh


def _to_dataset(results: dict[str, np.ndarray], index: np.ndarray, spec: SweepSpec):
    import xarray as xr

    data = {}
    for name, value in results.items():
        dims = ("episode", "step") if value.ndim == 2 else ("episode",)
        data[name.replace(".", "_")] = (dims, value)
    ds = xr.Dataset(data, coords={"episode": index})
    ds["reduction_max_percent"] = 100 * (1 - ds.max_moment_nm / ds.max_moment_off_nm)
    ds["reduction_mean_percent"] = 100 * (1 - ds.mean_moment_nm / ds.mean_moment_off_nm)
    ds.attrs.update(
        sweep=spec.source,
        fingerprint=spec.fingerprint(),
        axes=json.dumps(list(spec.axes)),
        mode=spec.mode,
    )
    return describe_sweep(ds)


def run_sweep(
    spec: SweepSpec,
    config: Config,
    out: str | Path,
    *,
    devices=None,
    progress: bool = True,
    dtype=None,
) -> Path:
    """Run (or resume) a sweep into ``out``; returns the merged ``results.nc``.

    Each chunk k covers episodes [k chunk_size, (k + 1) chunk_size) and is written as
    ``out/chunks/chunk_{k:06d}.nc`` through a temporary file and an atomic rename; chunks
    already there are skipped.

    As one of N processes of a job (:func:`srl_jax.app.processes.join`, ``jax.distributed``;
    ``out`` on a file system they share), process p runs the missing chunks k with
    k % N == p on its local devices; when all are written, process 0 merges them, and every
    process returns once ``results.nc`` is there. The chunks do not depend on N, so a job
    killed in any process completes when rerun with any number of processes, every
    episode exactly once.
    """
    from tqdm.auto import tqdm

    config, dtype = validated(config), check_dtype(dtype)
    out = Path(out)
    spec = _resumable(spec, out, dtype)
    chunks_dir = out / "chunks"
    chunks_dir.mkdir(parents=True, exist_ok=True)
    p_index, p_count = jax.process_index(), jax.process_count()
    manifest = out / "sweep.json"
    if p_index == 0:
        if not manifest.exists():
            info = dict(
                fingerprint=spec.fingerprint(),
                n_episodes=spec.n_episodes,
                chunk_size=spec.chunk_size,
                dtype=_dtype_name(dtype),
                spec=spec.dump(exclude={"source"}),
            )
            files.write_atomic(manifest, lambda p: p.write_text(json.dumps(info, indent=2)))
        for stale in chunks_dir.glob(".*.tmp"):  # a killed run's half-written files
            stale.unlink(missing_ok=True)
    barrier("srl_jax.sweep: set up")  # nobody writes before the stale files are gone

    devices = list(jax.local_devices() if devices is None else devices)
    n_chunks = -(-spec.n_episodes // spec.chunk_size)
    mine = [k for k in range(n_chunks) if k % p_count == p_index]
    todo = [k for k in mine if not (chunks_dir / f"chunk_{k:06d}.nc").exists()]
    done_episodes = sum(
        min(spec.chunk_size, spec.n_episodes - k * spec.chunk_size) for k in mine if k not in todo
    )
    bar = tqdm(
        total=sum(min(spec.chunk_size, spec.n_episodes - k * spec.chunk_size) for k in mine),
        initial=done_episodes,
        unit="episode",
        desc="sweep" if p_count == 1 else f"sweep, process {p_index}/{p_count}",
        disable=not progress,
        smoothing=0.1,
    )
    for k in todo:
        index = np.arange(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.n_episodes))
        ds = _to_dataset(_chunk_results(spec, config, index, devices, dtype), index, spec)
        files.write_atomic(
            chunks_dir / f"chunk_{k:06d}.nc", lambda p, ds=ds: ds.to_netcdf(p, engine="h5netcdf")
        )
        bar.update(len(index))
    bar.close()
    barrier("srl_jax.sweep: chunks written")
    if p_index == 0:
        merge_chunks(out, n_chunks)
    barrier("srl_jax.sweep: merged")
    return out / "results.nc"


def _dtype_name(dtype) -> str:
    return jnp.dtype(dtype or jnp.result_type(float)).name


def _resumable(spec: SweepSpec, out: Path, dtype) -> SweepSpec:
    """The spec to run into ``out``: refused if ``out`` holds another sweep, saying why.

    A folder started with another chunk size resumes with that one (the results do not
    depend on it). The batch and the precision change float32 results in their last
    digits, so a resume must use the folder's, or chunks of two would mix.
    """
    manifest = out / "sweep.json"
    if not manifest.exists():
        return spec
    old = json.loads(manifest.read_text())
    if old["fingerprint"] != spec.fingerprint():
        mine = json.loads(json.dumps(spec.dump(exclude={"chunk_size", "batch", "source"})))
        theirs = {k: v for k, v in old.get("spec", {}).items() if k not in ("chunk_size", "batch")}
        fields = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise InputError(
            f"{out}: holds another sweep (fingerprint {old['fingerprint']}, this spec's "
            f"{spec.fingerprint()}; they differ in {', '.join(fields) or 'their axes'}); "
            "allowed: the same spec to resume, or a new folder"
        )
    old_batch = old.get("spec", {}).get("batch", spec.batch)
    if old_batch != spec.batch:
        raise InputError(
            f"{out}: was run with batch {old_batch}, not {spec.batch} (the batch changes "
            "float32 results in their last digits: chunks of two batches would mix); "
            f"allowed: --batch {old_batch} to resume, or a new folder"
        )
    old_dtype = old.get("dtype", _dtype_name(dtype))
    if old_dtype != _dtype_name(dtype):
        raise InputError(
            f"{out}: was run in {old_dtype}, not {_dtype_name(dtype)}; allowed: --precision "
            f"{old_dtype} to resume, or a new folder"
        )
    if old["chunk_size"] != spec.chunk_size:
        warnings.warn(
            f"{out}: resuming with the folder's chunk size {old['chunk_size']} (asked "
            f"{spec.chunk_size}): the results do not depend on it",
            stacklevel=3,
        )
        spec = spec.model_copy(update={"chunk_size": old["chunk_size"]})
    return spec


def _strings_as_objects(ds):
    """Text columns as Python strings: concatenating fixed-width ones truncates to the first."""
    for name in ds.data_vars:
        if ds[name].dtype.kind == "U":
            ds[name] = ds[name].astype(object)
    return ds


def merge_chunks(out: Path, n_chunks: int) -> Path:
    """Concatenate the chunk files into ``out/results.nc`` (atomically)."""
    import xarray as xr

    paths = [out / "chunks" / f"chunk_{k:06d}.nc" for k in range(n_chunks)]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise RuntimeError(f"{out}: chunks not written yet: {missing[:5]}...")
    parts = [_strings_as_objects(xr.load_dataset(p, engine="h5netcdf")) for p in paths]
    merged = xr.concat(parts, dim="episode")
    files.write_atomic(out / "results.nc", lambda p: merged.to_netcdf(p, engine="h5netcdf"))
    return out / "results.nc"


def sweep(config: Config, spec: SweepSpec | dict, *, devices=None, dtype=None):
    """Run a sweep in memory and return its :class:`xarray.Dataset` (small sweeps).

    ``spec`` is a :class:`SweepSpec` or a mapping of its fields (``config`` is ignored:
    the given config is the base).
    """
    import xarray as xr

    config, dtype = validated(config), check_dtype(dtype)
    if isinstance(spec, dict):
        try:
            spec = SweepSpec.model_validate({**spec, "source": "<sweep>"})
        except pydantic.ValidationError as error:
            raise ConfigError(format_validation_error("<sweep>", error)) from None
    check_axes(spec, config)
    devices = list(jax.local_devices() if devices is None else devices)
    chunks = [
        np.arange(start, min(start + spec.chunk_size, spec.n_episodes))
        for start in range(0, spec.n_episodes, spec.chunk_size)
    ]
    if jax.process_count() == 1:
        parts = [
            _to_dataset(_chunk_results(spec, config, index, devices, dtype), index, spec)
            for index in chunks
        ]
        return xr.concat(parts, dim="episode")
    return _to_dataset(
        _gathered(spec, config, chunks, devices, dtype), np.arange(spec.n_episodes), spec
    )


def _gathered(spec, config, chunks, devices, dtype) -> dict[str, np.ndarray]:
    """Every episode's results, on every process of the job.

    Process p runs the chunks k with k % N == p; their outputs are gathered across the
    processes (the columns are a function of the episode index: recomputed). A
    process with no chunk runs episode 0 for the outputs' shapes and discards it.
    """
    p_index, p_count = jax.process_index(), jax.process_count()
    share = lambda p: [index for k, index in enumerate(chunks) if k % p_count == p]  # noqa: E731
    longest = max(max(1, sum(map(len, share(p)))) for p in range(p_count))
    mine = share(p_index)
    parts = [
        _chunk_results(spec, config, index, devices, dtype) for index in mine or [chunks[0][:1]]
    ]
    full = episode_columns(spec, config, np.arange(spec.n_episodes))
    outputs = {  # the computed ones: the columns (axes, a wearer's body) are in ``full``
        name: np.concatenate([part[name] for part in parts])
        for name in parts[0]
        if name not in full
    }
    index = np.full(longest, -1)
    if mine:
        index[: sum(map(len, mine))] = np.concatenate(mine)

    def pad(value):
        return np.concatenate(
            [value, np.zeros((longest - len(value), *value.shape[1:]), value.dtype)]
        )

    gathered, where = allgather(({n: pad(v if mine else v[:0]) for n, v in outputs.items()}, index))
    for name, values in gathered.items():
        result = np.zeros((spec.n_episodes, *values.shape[2:]), values.dtype)
        for p in range(p_count):
            valid = where[p] >= 0
            result[where[p][valid]] = values[p][valid]
        full[name] = result
    return full
