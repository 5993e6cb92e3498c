"""Tables and figures: the paper's Table I / II and F1 figure, closed-loop tables, plant descriptions."""
