"""What every layer uses: strict configs, provenance and atomic outputs, source keys and numba's
cache folder."""
