"""What a user runs: simulate, the paper's study, the offline optimum, sweeps, processes.

Validates each config once at its entry and imports every layer below.
"""
