"""Baseline environments and the per-process measurement script of the geometry track."""
