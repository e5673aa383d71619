"""Seeded evaluation of agents on the simulated cell (SViP now; end-to-end baselines later)."""
