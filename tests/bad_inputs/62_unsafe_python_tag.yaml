# expect: not valid (safe) YAML
!!python/object/apply:os.system ['echo pwned']
