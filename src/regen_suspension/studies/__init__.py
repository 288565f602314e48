"""The studies: the paper reproduction, the benchmark, evaluation, tuning, sensitivity, duty,
validation and sweeps, with their reports."""
