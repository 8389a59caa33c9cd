"""Name -> how to make it. Every object the five tasks need, plus user meshes added at run time."""

from __future__ import annotations

import functools
from typing import Any

from . import fingertip, lightbulb, peg, peg_transfer, plug, wiping
from .errors import UnknownAssetError
from .pairs import measured_clearances
from .spec import AssetSpec


def _measure(name: str):
    return functools.partial(measured_clearances, name)


ASSETS: dict[str, AssetSpec] = {s.name: s for s in (
    AssetSpec("lightbulb", lightbulb.LightbulbParams, lightbulb.generate_bulb,
              "E27 A60 bulb with a 7 TPI helical thread", lightbulb.bulb_hull_bounds, "lightbulb",
              lightbulb.GENERATOR_VERSION, "bulb_socket", _measure("lightbulb")),
    AssetSpec("bulb_socket", lightbulb.LightbulbParams, lightbulb.generate_socket,
              "E27 lampholder with a female thread and a thread-stop ledge", lightbulb.socket_hull_bounds,
              "lightbulb", lightbulb.GENERATOR_VERSION, "lightbulb", _measure("bulb_socket")),
    AssetSpec("plug", plug.PlugParams, plug.generate_plug, "two-pin (Europlug-like) power plug",
              plug.plug_hull_bounds, "plug", plug.GENERATOR_VERSION, "plug_socket", _measure("plug")),
    AssetSpec("plug_socket", plug.PlugParams, plug.generate_socket, "socket block with two pin holes",
              plug.socket_hull_bounds, "plug", plug.GENERATOR_VERSION, "plug", _measure("plug_socket")),
    AssetSpec("peg_round", peg.PegParams, peg.generate_round, "round peg", peg.peg_hull_bounds, "peg",
              peg.GENERATOR_VERSION, "hole_board", _measure("peg_round")),
    AssetSpec("peg_square", peg.PegParams, peg.generate_square, "square peg", peg.peg_hull_bounds, "peg",
              peg.GENERATOR_VERSION, "hole_board", _measure("peg_square")),
    AssetSpec("hole_board", peg.PegParams, peg.generate_board, "board with a round and a square hole",
              peg.board_hull_bounds, "peg", peg.GENERATOR_VERSION, "peg_round", _measure("hole_board")),
    AssetSpec("peg_transfer_board", peg_transfer.PegTransferParams, peg_transfer.generate_board,
              "peg-transfer board with two groups of posts", peg_transfer.board_hull_bounds, "peg_transfer",
              peg_transfer.GENERATOR_VERSION, "transfer_ring", _measure("peg_transfer_board")),
    AssetSpec("transfer_ring", peg_transfer.PegTransferParams, peg_transfer.generate_ring,
              "ring-shaped transfer peg", peg_transfer.ring_hull_bounds, "peg_transfer",
              peg_transfer.GENERATOR_VERSION, "peg_transfer_board", _measure("transfer_ring")),
    AssetSpec("plate", wiping.PlateParams, wiping.generate_plate, "dinner plate with a flat well",
              wiping.plate_hull_bounds, "wiping", wiping.GENERATOR_VERSION),
    AssetSpec("wiping_tool", wiping.WipingToolParams, wiping.generate_tool, "sponge pad with a knob handle",
              wiping.tool_hull_bounds, "wiping", wiping.GENERATOR_VERSION),
    AssetSpec("gelsight_fingertip", fingertip.FingertipParams, fingertip.generate_fingertip,
              "GelSight Mini fingertip (housing + gel link)", fingertip.fingertip_hull_bounds, "fingertip",
              fingertip.GENERATOR_VERSION),
)}


def resolve(name: str, params: Any = None, cache_dir: Any = None) -> tuple[AssetSpec, Any]:
    """(spec, params) of a generated asset (default params unless given) or of a user mesh
    registered with ``add_user_asset`` (its recorded params unless given).

    Raises:
        UnknownAssetError: no such asset.
        AssetParameterError: ``params`` is not of the asset's parameter class.
    """
    from .errors import AssetParameterError

    if name in ASSETS:
        spec = ASSETS[name]
    else:
        from .user_mesh import user_spec

        found = user_spec(name, cache_dir)
        if found is None:
            raise UnknownAssetError(f"unknown asset {name!r}; known: {', '.join(ASSETS)} "
                                    "(and user meshes added with `tacsim assets add`)")
        spec, recorded = found
        params = recorded if params is None else params
    if params is None:
        params = spec.params_cls()
    if not isinstance(params, spec.params_cls):
        raise AssetParameterError(f"asset {name!r} takes {spec.params_cls.__name__}, not {type(params).__name__}")
    return spec, params
