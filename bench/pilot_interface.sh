#!/bin/bash
# Interface pilot for issue 30 (results/PILOTS.md, "Interface pilot"): the same `vla`, the same 30 PegInHole
# demonstrations (placement 0.1, as the placement pilot), trained with the new action space (controller
# targets + gripper bit + preload state, per-task stats) and with the old one (delta actions), evaluated on the
# same 20 unseen draws (seed 1000). Resumable: re-running skips what is done (generate, train and eval resume).
#
#   bash bench/pilot_interface.sh RUN_DIR [STEPS]   # STEPS default 2000 (the `cpu` preset's); ~1.5 h on 2 cores
# Then: python bench/cpu_run_details.py episodes ... or read RUN_DIR/eval-*/summary.json
set -euo pipefail
R=$(realpath -m "${1:?usage: bench/pilot_interface.sh RUN_DIR [STEPS]}")
STEPS=${2:-2000}
cd "$(dirname "$0")/.."
T="${PYTHON:-.venv/bin/python} -m tacsim.cli.main"
stamp() { echo "== $(date -u +%H:%M:%S) $*"; }
mkdir -p "$R"
stamp demos
$T generate --task PegInHole --episodes 30 --seed 0 --mode full --camera-size 80 --tactile-scale 0.5 \
    --shard-size 5 --workers 2 --placement-scale 0.1 --out "$R/demos"
for space in target delta; do
    stamp "train vla ($space)"
    $T train policy --method vla --data "$R/demos" --out "$R/vla-$space.pt" --preset cpu --steps "$STEPS" \
        --action-space "$space" --quiet
    stamp "eval vla ($space)"
    $T eval --policy "$R/vla-$space.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 \
        --placement-scale 0.1 --out "$R/eval-vla-$space" --quiet
done
stamp done
