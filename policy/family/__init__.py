"""The policy family (issue 13): ResTacVLA and its baselines as named configurations of shared parts
(config.py), the observation encoder, the tactile pathways, the VLA and Diffusion Policy trunks, the
behaviour-cloning data and trainer, and the runtime behind `policy.load`. See docs/policy.md.

Stays cheap to import (no torch here): `policy.METHODS` comes from config.py.
"""
