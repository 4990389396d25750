"""Evaluation against recorded motion: held-out sentences, metrics, a baseline, tables, plots."""
