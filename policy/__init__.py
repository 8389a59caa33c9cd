"""Tactile encoders, the Cross-Modal Predictor, contact primitives and action experts."""
