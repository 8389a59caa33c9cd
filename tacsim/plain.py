"""Plain data (dicts, lists, numbers, strings, None) for JSON and YAML: configs, metrics, records.

The one conversion every writer uses: frozen dataclass configs (`to_dict`), evaluation records, stage
results and report tables.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


def to_plain(obj: Any) -> Any:
    """A plain copy of ``obj``, recursively.

    Dataclass instances become dicts of their fields, dict keys strings, tuples and lists lists, numpy
    arrays nested lists and numpy scalars Python numbers (``item()``: a float32 keeps its exact value);
    a float that is not finite (nan, inf) becomes None, so the JSON stays standard. Everything else is
    kept as it is.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, np.generic):
        return to_plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
