"""Evaluation: colour-pair sweeps, reports and videos."""
