#!/bin/bash
# Placement pilot for issue 15 (results/PILOTS.md, "Placement pilot"): with the tasks' initial placements narrowed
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
demos() {  # DIR TASK EPISODES SHARD_SIZE
    $T generate --task "$2" --episodes "$3" --seed 0 --mode full --camera-size 80 --tactile-scale 0.5 \
        --shard-size "$4" --workers 2 --placement-scale "$S" --out "$1/demos"
}
policy() {  # DIR METHOD TASK EVAL_EPISODES [train policy's extra arguments]
    local d=$1 m=$2 task=$3 n=$4; shift 4
    $T train policy --method "$m" --data "$d/demos" --out "$d/$m.pt" --preset cpu --steps 1500 --quiet "$@"
    $T eval --policy "$d/$m.pt" --task "$task" --episodes "$n" --seed 1000 --workers 2 --placement-scale "$S" \
        --out "$d/eval-$m" --quiet
}
mkdir -p "$one" "$five"
stamp one-task demos
demos "$one" PegInHole 40 4
stamp one-task vla
policy "$one" vla PegInHole 20
stamp one-task restacvla
$T train tactile-ae --data "$one/demos" --out "$one/ae.pt" --preset cpu --steps 600 --quiet
$T train cmp --data "$one/demos" --out "$one/cmp.pt" --preset cpu --steps 600 --tactile-ae "$one/ae.pt" --quiet
policy "$one" restacvla PegInHole 20 --cmp "$one/cmp.pt"
stamp five-task demos
demos "$five" all 20 2
stamp five-task vla
policy "$five" vla all 10
stamp done
