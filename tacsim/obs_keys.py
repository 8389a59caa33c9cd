"""The names of an episode env's observation streams: one home for the keys the env writes (tasks.env) and the
datasets, validators, policies and evaluator read. Kept free of imports, so that reading a corpus (validate,
retouch, merge) does not import the tasks and their physics (~0.5 s a process).
"""

from __future__ import annotations

from tacsim.view_cameras import CAMERA_VIEWS

IMAGE_KEYS = tuple(f"observation.images.{v}" for v in CAMERA_VIEWS)
TACTILE_IMAGE = "observation.tactile.image"
TACTILE_MARKERS = "observation.tactile.markers"
STATE = "observation.state"
# The impedance controller's target pose (xyz m, rotation vector rad; base frame) before this step's action:
# what the action moves (PandaGelSight.apply_action). In contact it sits force / stiffness away from the TCP,
# so a policy that reads it sees how hard it presses (issue 30).
CONTROLLER_TARGET = "observation.controller_target"
INSTRUCTION = "task"  # LeRobot's name for the language instruction
