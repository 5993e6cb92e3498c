"""What the planner plans on: the true plant (the paper's assumption), a prior scan of the same plant from
an earlier date (placed in the scene's frame, by ICP where it is not pre-aligned), or that prior with what
the mission has observed.  The camera, the world and the F1 reference always come from the true plant."""
