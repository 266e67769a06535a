# expect: not valid (safe) YAML
limbs: !!python/name:os.system
