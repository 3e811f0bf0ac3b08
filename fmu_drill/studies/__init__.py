"""Drilling studies on the coupled model: metrics and regime labels (sweeps build on them)."""

from ..numerics.metrics import CoupledMetrics, classify, coupled_metrics, fundamental_period

__all__ = ["CoupledMetrics", "classify", "coupled_metrics", "fundamental_period"]
