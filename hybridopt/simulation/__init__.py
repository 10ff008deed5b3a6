"""Simulation: event-based and time-stepping integrators, plans, verification replays."""
