"""Online RL and imitation learning on the grid's top-left region (thesis chapter 5, appendix B.2)."""
