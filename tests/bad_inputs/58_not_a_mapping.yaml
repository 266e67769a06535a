# expect: a config must be a mapping
- just
- a list
