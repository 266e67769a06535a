# expect: not valid (safe) YAML
limbs: [1, 2
