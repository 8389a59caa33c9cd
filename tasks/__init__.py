"""Contact-rich manipulation tasks on a Franka arm with a GelSight fingertip (Gymnasium API).

Importing the package registers every task id (``tacsim/PegInHole-v0``, ...) with Gymnasium.
"""

from tasks.base import PHASES, TASKS, Task, register_task, resolve_task  # noqa: F401
from tasks import catalog  # noqa: F401  (registers every task id)
from tasks.env import EnvConfig, TacsimEnv, make  # noqa: F401
