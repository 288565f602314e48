"""The compiled batch engine: the per-car layout, the right-hand side, the integrator and the
chunked driver (numba, float64, SI units)."""
