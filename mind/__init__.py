"""MIND: multi-modal integrated prediction and decision-making with AIME scenario trees."""

__version__ = "0.1.0"
