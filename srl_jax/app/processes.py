"""Several cooperating processes, on one host or many, through ``jax.distributed``.

A sweep runs as one job over N processes on JAX's multi-controller runtime: each process
joins with :func:`join` (the coordinator's address, the number of processes and its own
id, given or read from the cluster's environment the way ``jax.distributed`` reads it),
works on its share, and meets the others at :func:`barrier`. One process needs none of
this: :func:`join` with nothing given and no cluster in the environment does nothing.

On CPU the processes talk through gloo, the CPU collectives JAX ships; on GPUs, NCCL.
"""

from __future__ import annotations

import os

import numpy as np

from srl_jax.core.checks import InputError

__all__ = ["allgather", "barrier", "cluster_in_environment", "join"]

# (variable, what) of launchers that start one process per task, as jax.distributed's own
# cluster detection reads them: a count above 1 means a multi-process job.
_LAUNCHERS = (("SLURM_STEP_NUM_TASKS", "SLURM"), ("SLURM_NTASKS", "SLURM"),
              ("OMPI_COMM_WORLD_SIZE", "Open MPI"))  # fmt: skip


def cluster_in_environment() -> str | None:
    """The launcher that started this process as one of several (SLURM, Open MPI), or None."""
    for variable, launcher in _LAUNCHERS:
        value = os.environ.get(variable, "")
        if value.isdigit() and int(value) > 1:
            return launcher
    return None


def _address(coordinator: str) -> str:
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(
            f"--coordinator {coordinator!r} is not allowed; allowed: HOST:PORT, e.g. "
            "node001:12355 (the address of process 0, reachable from every process)"
        )
    return coordinator


def join(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
) -> tuple[int, int]:
    """Join the job's processes; returns (this process's id, the number of processes).

    Give all three of ``coordinator`` (``HOST:PORT`` of process 0), ``num_processes`` and
    ``process_id``, or none: then a launcher's environment (SLURM's ``srun``, Open MPI's
    ``mpirun``) is read by ``jax.distributed.initialize``, and without one this is a single
    process and nothing happens. Call it before anything else uses JAX.
    """
    import jax

    given = {"--coordinator": coordinator, "--num-processes": num_processes,
             "--process-id": process_id}  # fmt: skip
    missing = [name for name, value in given.items() if value is None]
    if jax.distributed.is_initialized():
        return jax.process_index(), jax.process_count()
    if len(missing) == 3:
        if cluster_in_environment() is None:
            return 0, 1
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
        jax.distributed.initialize()
        return jax.process_index(), jax.process_count()
    if missing:
        raise InputError(
            f"{', '.join(missing)}: missing: give --coordinator, --num-processes and "
            "--process-id together (or none, on one process or under srun/mpirun)"
        )
    if not isinstance(num_processes, int) or num_processes < 1:
        raise InputError(f"--num-processes {num_processes!r} is not allowed; allowed: >= 1")
    if not isinstance(process_id, int) or not 0 <= process_id < num_processes:
        raise InputError(
            f"--process-id {process_id!r} is not allowed; allowed: 0..{num_processes - 1}"
        )
    address = _address(coordinator)
    if num_processes == 1:
        return 0, 1
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(
        coordinator_address=address, num_processes=num_processes, process_id=process_id
    )
    return jax.process_index(), jax.process_count()


def barrier(name: str) -> None:
    """Wait until every process of the job gets here (nothing to wait for on one)."""
    import jax

    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def allgather(tree):
    """Every process's ``tree`` of arrays, stacked along a new leading process axis."""
    import jax
    from jax.experimental import multihost_utils

    if jax.process_count() == 1:
        return jax.tree.map(lambda x: np.asarray(x)[None], tree)
    return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=False))
