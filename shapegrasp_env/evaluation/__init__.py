"""Evaluation of grasp-selection policies: episode runner, statistics, reports, the paper's
experiments (``reproduce``) and the learner's training loop (``training``).

Nothing heavy is imported here; import the submodules you need.
"""
