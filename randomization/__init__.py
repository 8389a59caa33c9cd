"""Perturbation and domain-randomization specs, seeded samplers and the data factory."""
