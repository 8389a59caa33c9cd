"""Every shipped task, imported so that each class registers its id (``tasks.base.register_task``).

Below both the package (``tasks/__init__``, which exposes the registry) and ``tasks.env`` (whose
``make`` needs the ids registered), so neither imports the other for it.
"""

from tasks import lightbulb_screwing, peg_in_hole, peg_transfer, plate_wiping, plug_insertion  # noqa: F401  (registers)
