"""Contact-rich manipulation tasks on a Franka arm with a GelSight fingertip (Gymnasium API).

Importing the package registers every task id (``tacsim/PegInHole-v0``, ...) with Gymnasium.
"""

from tasks.base import PHASES, TASKS, Task, register_task, resolve_task  # noqa: F401
from tasks import lightbulb_screwing, peg_in_hole, peg_transfer, plate_wiping, plug_insertion  # noqa: F401  (registers)
from tasks.env import EnvConfig, TacsimEnv, make  # noqa: F401
