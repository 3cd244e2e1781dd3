"""Graph MARL on the room graph (thesis chapter 4): the graph-attention actor-critic and its baselines."""
