"""The paper's offline runs: one plant x budget x method on HPR (or rendered) visibility and Euclidean tours."""
