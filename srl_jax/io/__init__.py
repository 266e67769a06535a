"""Results, reports and figures: what srl_jax writes and draws (files only here and above).

Imports setup and below.
"""
