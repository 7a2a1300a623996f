"""Baseline controllers from the other papers in ../shared/papers/ (pure math, no simulator)."""
