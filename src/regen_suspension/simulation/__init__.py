"""The simulator: a batch of cars on the engine, its set-up and results, and the first run's
compilation in a helper process."""
