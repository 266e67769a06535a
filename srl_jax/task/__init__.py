"""What a planner is scored by: the Task, the objective's terms, one step's problem, a window's.

:mod:`~srl_jax.task.task` (the :class:`~srl_jax.task.task.Task`: the stage cost and the
constraints, for every consumer), :mod:`~srl_jax.task.objective` (the terms),
:mod:`~srl_jax.task.step` (the held acceleration's cost and feasible box),
:mod:`~srl_jax.task.window` (a receding plan's window). Imports physics and the core.
"""
