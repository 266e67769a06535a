# expect: a config must be a mapping
42
