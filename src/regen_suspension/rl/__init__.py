"""The learning stack: the SB3 adapter, PPO training, trained policies and their export."""
