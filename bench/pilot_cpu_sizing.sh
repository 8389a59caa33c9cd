#!/bin/bash
# Sizing pilot for issue 15 (results/PILOTS.md, "Sizing pilot"): can a learned policy succeed at all at a CPU size
# deeper than the `cpu` preset's? One task (PegInHole), 100 expert demonstrations, `vla` at 3000 steps (the
# cpu preset trains 800 over five tasks), 20 evaluation episodes on unseen draws (seed 1000); `vla` on its
# own training draws (seed 0, which `tacsim eval` refuses) to tell fit from generalization; `vla` without the
# random image shift (+-4 px is +-25 mm at the fixed cameras). WITH_RESTAC=1 adds the tactile AE, the CMP
# and `restacvla` at the same size (not run on 2026-12-20). Then:
#   python bench/pilot_cpu_sizing_report.py RUN_DIR
#
#   bash bench/pilot_cpu_sizing.sh RUN_DIR    # ~1.5 h on the 2-core VM when idle; re-running resumes each stage
set -euo pipefail
R=$(realpath -m "${1:?usage: bench/pilot_cpu_sizing.sh RUN_DIR}")
cd "$(dirname "$0")/.."
T="python -m tacsim.cli.main"
stamp() { echo "== $(date -u +%H:%M:%S) $*"; }
mkdir -p "$R"
stamp demos
$T generate --task PegInHole --episodes 100 --seed 0 --mode full --camera-size 80 --tactile-scale 0.5 \
    --shard-size 4 --workers 2 --out "$R/demos"
stamp vla
$T train policy --method vla --data "$R/demos" --out "$R/vla.pt" --preset cpu --steps 3000 --quiet
stamp eval-vla
$T eval --policy "$R/vla.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 --out "$R/eval-vla" --no-progress
stamp eval-vla-training-draws
python - "$R/vla.pt" "$R/eval-vla-training-draws" <<'PY'
import sys
from policy.eval import EvalConfig, run_eval, runner
runner._check_seed = lambda cfg, ids, policy: None  # on purpose: the training draws (diagnostic only)
print(run_eval(EvalConfig(policy=sys.argv[1], tasks=("PegInHole",), episodes=20, seed=0, workers=2,
                          out=sys.argv[2]), progress=False)["tasks"])
PY
stamp vla-noshift
python - "$R" <<'PY'
import sys
import policy
from policy.family import config as PC
t = PC.replace(PC.train_preset("cpu"), steps=3000, image_shift_px=0)
print(policy.train_policy(f"{sys.argv[1]}/demos", f"{sys.argv[1]}/vla-noshift.pt", "vla", "cpu", train_cfg=t,
                          progress=False))
PY
stamp eval-vla-noshift
$T eval --policy "$R/vla-noshift.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 \
    --out "$R/eval-vla-noshift" --no-progress
if [ "${WITH_RESTAC:-0}" = 1 ]; then
    stamp ae
    $T train tactile-ae --data "$R/demos" --out "$R/ae.pt" --preset cpu --steps 600 --quiet
    stamp cmp
    $T train cmp --data "$R/demos" --out "$R/cmp.pt" --preset cpu --steps 600 --tactile-ae "$R/ae.pt" --quiet
    stamp restacvla
    $T train policy --method restacvla --data "$R/demos" --out "$R/restacvla.pt" --cmp "$R/cmp.pt" --preset cpu \
        --steps 3000 --quiet
    stamp eval-restacvla
    $T eval --policy "$R/restacvla.pt" --task PegInHole --episodes 20 --seed 1000 --workers 2 \
        --out "$R/eval-restacvla" --no-progress
fi
stamp done
