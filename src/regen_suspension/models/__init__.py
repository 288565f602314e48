"""The physical models: parameter classes (SI units, validated, frozen) and their equations,
written once for numpy and the compiled engine."""
