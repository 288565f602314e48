"""Physics core: numpy only, SI units, float64, batched on axis 0."""
