"""Load controllers and the closed loop (numpy and numba only: no torch)."""
