#!/bin/bash
# Placement pilot for issue 15 (RESULTS.md, "Placement pilot"): with the tasks' initial placements narrowed
# (--placement-scale, docs/tasks.md), does a learned policy at a CPU size get to the contact phase, and does
# touch then help? Two parts, each resumable (re-running skips what is done):
#   one task:   PegInHole, 40 demonstrations, `vla` and `restacvla` (tactile AE and CMP 600 steps each) at
#               1500 steps, 20 evaluation episodes each on unseen draws (seed 1000);
#   five tasks: 20 demonstrations a task (the `cpu` preset's corpus), one multi-task `vla` at 1500 steps,
#               10 evaluation episodes a task.
# Then: python bench/pilot_cpu_sizing_report.py RUN_DIR
#
#   bash bench/pilot_placement.sh RUN_DIR [SCALE]   # SCALE default 0.1; ~2 h on the 2-core VM beside other work
set -euo pipefail
R=$(realpath -m "${1:?usage: bench/pilot_placement.sh RUN_DIR [SCALE]}")
S=${2:-0.1}
cd "$(dirname "$0")/.."
T="python -m tacsim.cli.main"
stamp() { echo "== $(date -u +%H:%M:%S) $*"; }
one=$R/peg; five=$R/five
mkdir -p "$one" "$five"
stamp one-task demos
$T generate --task PegInHole --episodes 40 --seed 0 --mode full --camera-size 80 --tactile-scale 0.5 \
    --shard-size 4 --workers 2 --placement-scale "$S" --out "$one/demos"
stamp one-task vla
$T train policy --method vla --data "$one/demos" --out "$one/vla.pt" --preset cpu --steps 1500 --quiet
$T eval --policy "$one/vla.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 --placement-scale "$S" \
    --out "$one/eval-vla" --no-progress
stamp one-task restacvla
$T train tactile-ae --data "$one/demos" --out "$one/ae.pt" --preset cpu --steps 600 --quiet
$T train cmp --data "$one/demos" --out "$one/cmp.pt" --preset cpu --steps 600 --tactile-ae "$one/ae.pt" --quiet
$T train policy --method restacvla --data "$one/demos" --out "$one/restacvla.pt" --cmp "$one/cmp.pt" --preset cpu \
    --steps 1500 --quiet
$T eval --policy "$one/restacvla.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 --placement-scale "$S" \
    --out "$one/eval-restacvla" --no-progress
stamp five-task demos
$T generate --task all --episodes 20 --seed 0 --mode full --camera-size 80 --tactile-scale 0.5 \
    --shard-size 2 --workers 2 --placement-scale "$S" --out "$five/demos"
stamp five-task vla
$T train policy --method vla --data "$five/demos" --out "$five/vla.pt" --preset cpu --steps 1500 --quiet
$T eval --policy "$five/vla.pt" --task all --episodes 10 --seed 1000 --workers 2 --placement-scale "$S" \
    --out "$five/eval-vla" --no-progress
stamp done
