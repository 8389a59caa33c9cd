"""Configs and runners that regenerate the paper's tables and figures in simulation."""
