"""tacsim: visuo-tactile robot simulation core.

PyBullet owns physics and contact, SAPIEN renders cameras and the tactile sensor's depth, and a
depth-to-marker optical model turns that depth into GelSight-Mini-like images.
"""

__version__ = "0.1.0"

from tacsim.native_io import quiet_native_output as _quiet

# PyBullet prints its build banner to fd 2 when first imported; import it once here, quietly, so
# every later `import pybullet` (tasks, the world, the factory's workers) is a silent cache hit.
try:
    with _quiet():
        import pybullet as _pybullet  # noqa: F401
except ModuleNotFoundError:  # the sensor's optics need no physics: a GPU image without PyBullet runs them
    pass
