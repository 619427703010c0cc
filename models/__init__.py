"""Diagnosers trained on synthetic corpora."""
