"""Entry-point tasks run by ``evaluate.py`` (prediction, AIME effectiveness, closed loop)."""
