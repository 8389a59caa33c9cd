"""Insertion pairs: which part goes into which counterpart, where, and with what clearance.

For each pair this module knows the nominal *probe pose*: the part coaxial with its counterpart and
partly inserted, clear of every floor and ledge, so that the smallest gap between the two sets of
collision hulls is the radial (or per-side) clearance. The builder records that gap, measured by
PyBullet on the analytic hulls, as ``clearance_measured_mm`` in both halves' meta; the tests measure
it again on the URDFs read back from the cache.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from . import lightbulb, peg, peg_transfer, plug
from .measure import min_gap_mm


@dataclass(frozen=True)
class InsertionPair:
    """``part`` goes into ``counterpart`` along -z of the counterpart frame.

    ``probe_origin_mm(params)`` is the part's asset-frame origin, in the counterpart's asset frame,
    at the probe pose (same orientation). ``inserted_origin_mm(params)`` is where it comes to rest
    when dropped in aligned (fully inserted, or on the thread-stop ledge for the bulb), and
    ``blocked_origin_z_mm(params)`` where its lowest collision face rests on the counterpart's top
    when it is offset laterally by more than the clearance.
    """

    part: str
    counterpart: str
    params_cls: type
    clearance: Callable[[Any], float]
    probe_origin_mm: Callable[[Any], tuple[float, float, float]]
    inserted_origin_mm: Callable[[Any], tuple[float, float, float]]
    blocked_origin_z_mm: Callable[[Any], float]
    part_hulls: Callable[[Any], list]  # analytic hulls that meet the counterpart (part frame, mm)
    counterpart_hulls: Callable[[Any], list]  # counterpart frame, mm


def _bulb_probe(p: lightbulb.LightbulbParams):
    return (0.0, 0.0, p.mouth_z_mm - p.engagement_depth_mm - p.thread_start_z_mm + 2.0)


def _socket_hulls(p):
    geo = lightbulb.generate_socket(p)
    return [h for link in geo.links for h in link.hulls + [b.mesh() for b in link.boxes]]


PAIRS: tuple[InsertionPair, ...] = (
    InsertionPair(
        "lightbulb", "bulb_socket", lightbulb.LightbulbParams,
        clearance=lambda p: p.socket_clearance_mm,
        probe_origin_mm=_bulb_probe,
        inserted_origin_mm=lambda p: (0.0, 0.0, p.mouth_z_mm - p.engagement_depth_mm - p.thread_start_z_mm),
        blocked_origin_z_mm=lambda p: p.mouth_z_mm - p.thread_start_z_mm,
        part_hulls=lambda p: lightbulb.generate_bulb(p).links[0].hulls,
        counterpart_hulls=_socket_hulls,
    ),
    InsertionPair(
        "plug", "plug_socket", plug.PlugParams,
        clearance=lambda p: p.clearance_mm,
        probe_origin_mm=lambda p: (0.0, 0.0, p.face_z_mm + p.pin_length_mm - 10.0),
        inserted_origin_mm=lambda p: (0.0, 0.0, p.face_z_mm),
        blocked_origin_z_mm=lambda p: p.face_z_mm + p.pin_length_mm,
        part_hulls=plug.pin_hulls,
        counterpart_hulls=lambda p: plug.generate_socket(p).links[0].hulls,
    ),
    InsertionPair(
        "peg_round", "hole_board", peg.PegParams,
        clearance=lambda p: p.clearance_mm,
        probe_origin_mm=lambda p: (*p.round_center, p.board_height_mm - p.hole_depth_mm / 2),
        inserted_origin_mm=lambda p: (*p.round_center, p.board_height_mm - p.hole_depth_mm),
        blocked_origin_z_mm=lambda p: p.board_height_mm,
        part_hulls=lambda p: [peg.round_peg_hull(p)],
        counterpart_hulls=lambda p: peg.generate_board(p).links[0].hulls,
    ),
    InsertionPair(
        "peg_square", "hole_board", peg.PegParams,
        clearance=lambda p: p.clearance_mm,
        probe_origin_mm=lambda p: (*p.square_center, p.board_height_mm - p.hole_depth_mm / 2),
        inserted_origin_mm=lambda p: (*p.square_center, p.board_height_mm - p.hole_depth_mm),
        blocked_origin_z_mm=lambda p: p.board_height_mm,
        part_hulls=lambda p: [peg.square_peg_hull(p)],
        counterpart_hulls=lambda p: peg.generate_board(p).links[0].hulls,
    ),
    InsertionPair(
        "transfer_ring", "peg_transfer_board", peg_transfer.PegTransferParams,
        clearance=lambda p: p.clearance_mm,
        probe_origin_mm=lambda p: (*p.post_centers()[0], p.board_height_mm + p.post_height_mm / 2),
        inserted_origin_mm=lambda p: (*p.post_centers()[0], p.board_height_mm),
        blocked_origin_z_mm=lambda p: p.board_height_mm + p.post_height_mm,
        part_hulls=peg_transfer.ring_hulls,
        counterpart_hulls=lambda p: [peg_transfer.post_hull(p, c) for c in p.post_centers()],
    ),
)


def pairs_of(name: str) -> list[InsertionPair]:
    return [pr for pr in PAIRS if name in (pr.part, pr.counterpart)]


def measured_clearances(name: str, params: Any) -> dict[str, Any]:
    """Smallest gap (mm) at the probe pose for every pair ``name`` belongs to, keyed by the pair."""
    out = {}
    for pr in pairs_of(name):
        gap = min_gap_mm(pr.counterpart_hulls(params), pr.part_hulls(params), pr.probe_origin_mm(params))
        out[f"{pr.part}->{pr.counterpart}"] = gap
    return {"clearance_measured_mm": out} if out else {}
