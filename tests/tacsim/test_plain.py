"""tacsim.plain.to_plain: the one conversion to JSON-plain data (configs, eval records, stage results, tables)."""

import dataclasses
import json
import math

import numpy as np

from tacsim.plain import to_plain


@dataclasses.dataclass(frozen=True)
class _Inner:
    sizes: tuple[int, ...] = (1, 2)


@dataclasses.dataclass(frozen=True)
class _Outer:
    name: str = "x"
    inner: _Inner = dataclasses.field(default_factory=_Inner)
    table: dict = dataclasses.field(default_factory=lambda: {"default": (3, 4)})


def test_dataclasses_become_dicts_and_tuples_lists():
    assert to_plain(_Outer()) == {"name": "x", "inner": {"sizes": [1, 2]}, "table": {"default": [3, 4]}}


def test_numpy_scalars_and_arrays_become_python_numbers_with_their_exact_values():
    out = to_plain({"f32": np.float32(0.1), "f64": np.float64(0.1), "i": np.int64(7), "b": np.bool_(True),
                    "a": np.arange(4, dtype=np.int32).reshape(2, 2), 3: (np.float32(1.5),)})
    assert out == {"f32": float(np.float32(0.1)), "f64": 0.1, "i": 7, "b": True, "a": [[0, 1], [2, 3]], "3": [1.5]}
    assert type(out["f32"]) is float and type(out["i"]) is int and type(out["b"]) is bool
    # A float writes exactly as before the conversion (repr of the same double).
    assert json.dumps(out["f32"]) == repr(float(np.float32(0.1)))


def test_non_finite_floats_become_none_so_the_json_is_standard():
    out = to_plain([math.nan, math.inf, -math.inf, np.float64("nan"), np.float32("inf"), np.array([1.0, np.nan])])
    assert out == [None, None, None, None, None, [1.0, None]]
    json.dumps(out, allow_nan=False)


def test_everything_else_is_kept():
    assert to_plain(None) is None and to_plain("s") == "s" and to_plain(3) == 3 and to_plain(0.25) == 0.25
