"""The physics: kinematics, the moment at T10, the motions, feasibility; both backends.

The closed form (:mod:`~srl_jax.physics.dynamics`) and MuJoCo XLA
(:mod:`~srl_jax.physics.mjx_backend`, :mod:`~srl_jax.physics.mjx_scoring`), with the MJCF
that MuJoCo's sensors check them against (:mod:`~srl_jax.physics.mjcf`). Imports the core.
"""
