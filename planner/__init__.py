"""uavrelay's planner: the paper's robust energy-efficient relay optimiser, done right.

Imports nothing from the rest of uavrelay. Modules are named after the concept they hold:
``scenario`` (inputs), ``channel`` and ``energy`` (the physical models), ``evaluate`` (the one
evaluator of every reported figure), ``trajectory`` (the plan and its file format).
"""
