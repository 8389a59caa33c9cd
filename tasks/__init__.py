"""Contact-rich manipulation tasks on a Franka arm with a GelSight fingertip (Gymnasium API)."""
