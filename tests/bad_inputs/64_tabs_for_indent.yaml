# expect: not valid (safe) YAML
planner:
	n_candidates: 3
