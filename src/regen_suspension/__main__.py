"""``python -m regen_suspension`` runs the command line."""

from .cli import main

main()
