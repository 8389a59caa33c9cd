"""tacsim: visuo-tactile robot simulation core.

PyBullet owns physics and contact, SAPIEN renders cameras and the tactile sensor's depth, and a
depth-to-marker optical model turns that depth into GelSight-Mini-like images.
"""

__version__ = "0.1.0"
