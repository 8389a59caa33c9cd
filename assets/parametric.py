"""The generated assets: name -> AssetSpec (parameters, generator, hull bounds) of every object the five
tasks need.

A table of its own, below both `registry` (which resolves a name to a generated or a user asset) and
`user_mesh` (which refuses a user name that a generated asset already takes).
"""

from __future__ import annotations

import functools

from . import fingertip, lightbulb, peg, peg_transfer, plug, wiping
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
