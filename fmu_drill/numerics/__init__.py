"""Numerics: dense delay history (Hermite), breaking points, integrators."""
