"""The layer's step, the episode scan, the offline optimum, the API for other planners.

Imports the planners and everything below them; never a config.
"""
