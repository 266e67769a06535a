"""The core: every pytree and static spec, the errors and the physical quantities.

Imports jax and numpy only (:mod:`srl_jax.core.types`, :mod:`srl_jax.core.checks`); every
other layer imports it.
"""
