"""Metrics: prediction (official av2 functions) and closed-loop driving."""
