"""The design catalogue: the paper's prototype, the vehicle RSAs, the vehicles and their corners,
gear sizing and load maps."""
