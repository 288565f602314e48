"""Studies built on the physics: rollouts, benchmark grids, reports and plots."""
