"""Solving: Ipopt, complementarity strategies, guesses, residuals, the Solution, the run pipeline."""
