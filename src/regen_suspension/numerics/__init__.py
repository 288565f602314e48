"""Portable arithmetic: the same bits on every CPU (compiled exp, log, pow, trig, FFT, small linear
algebra), and the ``@formula`` decorator that compiles a model's equation once for numpy and the
engine."""
