"""Controllers and the learning stack: the only subpackage that imports torch and SB3."""
