"""From YAML to numbers: the config schema, anthropometry, model files and the build.

:mod:`~srl_jax.setup.build` turns a validated :class:`~srl_jax.setup.config.Config` into the
system, the planner's static and numeric parts and the objective. Imports the layers below.
"""
