"""Ride, comfort (ISO 2631-1) and energy metrics. No physics, no gym."""
