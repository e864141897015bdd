"""Learners: each turns experience into weights, with its own config dataclass.

A learner knows the networks, the adders and `core.Learner`, and nothing of the methods that use
it (`agents/methods/`).
"""
