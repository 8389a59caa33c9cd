#!/usr/bin/env bash
# The LeRobot compatibility check with the real client (issue 18): `make check-lerobot`.
#
# Shows LeRobot refusing a format-1 dataset (the test fixture) and loading it after `tacsim dataset upgrade`;
# generates a `--mode full` and a `--mode cmp` dataset (2 tasks) with tacsim, loads each with LeRobot's
# `LeRobotDataset` from a local root, offline, checks its task strings, frame and stats shapes and
# decoded frames against tacsim's own reader, then trains ACT for 2 steps on it with `lerobot-train`.
# Not part of `make test`: the client's virtualenv is ~5 GB (torch from PyPI is the CUDA build, the
# only Linux build PyPI has). It is built once, outside the repository, and reused.
#
#   LEROBOT_VENV    where the client's virtualenv lives (default ~/.cache/tacsim/lerobot-venv)
#   LEROBOT_PYTHON  a Python >= 3.12 to build it with (LeRobot 0.6.1 requires >= 3.12). Default: the first
#                   of python3.12, python3.13, python3.14, python3 on PATH, then pyenv's installed versions
#                   (newest first), that runs and is >= 3.12 (a pyenv shim of a version not installed is
#                   skipped), else CPython 3.13 built from Debian's source package
#                   (scripts/build_python_debian.sh; ~5 min once on 2 cores), as on tacsim's Debian 12
#                   machines, whose only Python is 3.11.
#   --print-python  print the Python it would build the virtualenv with, and stop.
#   CHECK_DIR       where the datasets, references and training output go (default out/check-lerobot)
#   --setup-only    build the virtualenv and stop.
#
# CPU-heavy steps run under `nice -n 19`. Prints one line per check and `LEROBOT CHECK PASSED` last.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
LEROBOT_VENV="${LEROBOT_VENV:-$HOME/.cache/tacsim/lerobot-venv}"
CHECK_DIR="${CHECK_DIR:-$REPO/out/check-lerobot}"
TACSIM_PY="$REPO/.venv/bin/python"
# The pins: LeRobot 0.6.1 (its torch range is >=2.7,<2.12, torchvision <0.27) and the torch pair in it.
PINS=("lerobot[dataset,training]==0.6.1" "torch==2.11.0" "torchvision==0.26.0")

case "$LEROBOT_VENV" in "$REPO"/*) echo "LEROBOT_VENV must be outside the repository ($REPO)" >&2; exit 2 ;; esac

new_enough() {  # PYTHON: runs, and is >= 3.12 (a pyenv shim for a version not installed does not run)
    "$1" -c 'import sys; assert sys.version_info >= (3, 12)' >/dev/null 2>&1
}

find_python() {
    if [ -n "${LEROBOT_PYTHON:-}" ]; then
        new_enough "$LEROBOT_PYTHON" \
            || { echo "LEROBOT_PYTHON=$LEROBOT_PYTHON does not run or is older than 3.12; LeRobot 0.6.1 needs >= 3.12" >&2; exit 2; }
        echo "$LEROBOT_PYTHON"; return
    fi
    # Each candidate is tried, not just found: PATH may hold a pyenv shim whose version is not installed.
    local p
    for p in python3.12 python3.13 python3.14 python3; do
        if command -v "$p" >/dev/null 2>&1 && new_enough "$(command -v "$p")"; then command -v "$p"; return; fi
    done
    for p in $(ls -d "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.*/bin/python3 2>/dev/null | sort -V -r); do
        if new_enough "$p"; then echo "$p"; return; fi
    done
    local built="$HOME/.cache/tacsim/python3.13/bin/python3.13"
    if [ "${PRINT_ONLY:-}" = 1 ]; then echo "none (would build $built)"; return; fi
    if [ ! -x "$built" ]; then
        echo "no Python >= 3.12 on PATH or in pyenv: building CPython 3.13 from Debian's source package (once)" >&2
        nice -n 19 bash "$REPO/scripts/build_python_debian.sh" "$HOME/.cache/tacsim/python3.13" >&2
    fi
    echo "$built"
}

if [ "${1:-}" = "--print-python" ]; then PRINT_ONLY=1 find_python; exit 0; fi

setup_venv() {
    if [ -x "$LEROBOT_VENV/bin/lerobot-train" ] && [ -f "$LEROBOT_VENV/.tacsim-pins" ] \
        && [ "$(cat "$LEROBOT_VENV/.tacsim-pins")" = "${PINS[*]}" ]; then
        return
    fi
    local py
    py="$(find_python)"
    new_enough "$py" || { echo "$py does not run or is older than 3.12; LeRobot 0.6.1 needs >= 3.12 (set LEROBOT_PYTHON)" >&2; exit 2; }
    echo "building the LeRobot virtualenv in $LEROBOT_VENV with $("$py" --version) (~5 GB, once)"
    "$py" -m venv "$LEROBOT_VENV"
    nice -n 19 "$LEROBOT_VENV/bin/python" -m pip install -q --upgrade pip
    nice -n 19 "$LEROBOT_VENV/bin/python" -m pip install -q "${PINS[@]}"
    echo "${PINS[*]}" > "$LEROBOT_VENV/.tacsim-pins"
}

setup_venv
"$LEROBOT_VENV/bin/python" -c 'import sys, lerobot, torch, datasets, av; print(f"client: python {sys.version.split()[0]}, lerobot {lerobot.__version__}, torch {torch.__version__}, datasets {datasets.__version__}, av {av.__version__}")'
[ "${1:-}" = "--setup-only" ] && exit 0

[ -x "$TACSIM_PY" ] || bash "$REPO/scripts/install.sh"
mkdir -p "$CHECK_DIR"
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 HF_HOME="$CHECK_DIR/hf-home" WANDB_MODE=disabled

load() {  # DATASET REF: the client's checks; its warnings (torchcodec's fallback traceback) go to a log
    nice -n 19 "$TACSIM_PY" "$REPO/scripts/lerobot_check/tacsim_reference.py" "$1" "$2"
    nice -n 19 "$LEROBOT_VENV/bin/python" "$REPO/scripts/lerobot_check/load_with_lerobot.py" "$1" "$2" \
        2> "$2.stderr" || { tail -20 "$2.stderr"; exit 1; }
}

# A format-1 dataset (tacsim before issue 18; the test fixture): the client refuses it, upgraded it loads.
old="$CHECK_DIR/format1"
rm -rf "$old" && cp -r "$REPO/tests/randomization/dataset/data/format1" "$old"
echo "== format 1 (tests/randomization/dataset/data/format1)"
nice -n 19 "$LEROBOT_VENV/bin/python" - "$old" 2> "$old.stderr" <<'PY'
import sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
try:
    LeRobotDataset("tacsim/format1", root=sys.argv[1], video_backend="pyav")
except Exception as exc:
    cause = exc.__cause__ or exc.__context__
    print(f"ok as before the fix, LeRobotDataset refuses it: {type(exc).__name__} <- {type(cause).__name__}: {cause}")
else:
    raise SystemExit("FAILED: a format-1 dataset loaded; the fixture no longer shows the old form")
PY
"$REPO/.venv/bin/tacsim" dataset validate "$old" | sed -n 1p || true
"$REPO/.venv/bin/tacsim" dataset upgrade "$old" | sed -n 1p
load "$old" "$CHECK_DIR/format1-ref"

for mode in full cmp; do
    ds="$CHECK_DIR/$mode"
    rm -rf "$ds" "$CHECK_DIR/train-$mode"
    echo "== $mode: tacsim generate (2 tasks, 1 episode each)"
    nice -n 19 "$REPO/.venv/bin/tacsim" generate --task PegInHole,PlugInsertion --episodes 1 --mode "$mode" --seed 0 \
        --out "$ds" | tail -1
    nice -n 19 "$REPO/.venv/bin/tacsim" dataset validate "$ds" | tail -1
    echo "== $mode: LeRobotDataset"
    load "$ds" "$CHECK_DIR/$mode-ref"
    # full: LeRobot's default, ImageNet statistics for the cameras (it still needs an entry per video key);
    # cmp: the dataset's own per-channel video statistics.
    imagenet=$([ "$mode" = full ] && echo true || echo false)
    echo "== $mode: lerobot-train (ACT, 2 steps, CPU, --dataset.use_imagenet_stats=$imagenet)"
    nice -n 19 "$LEROBOT_VENV/bin/lerobot-train" --dataset.repo_id="tacsim/check-$mode" --dataset.root="$ds" \
        --dataset.video_backend=pyav --dataset.use_imagenet_stats="$imagenet" --policy.type=act --policy.device=cpu --policy.push_to_hub=false \
        --policy.pretrained_backbone_weights=null --steps=2 --batch_size=2 --num_workers=0 --log_freq=1 \
        --save_checkpoint=false --wandb.enable=false --output_dir="$CHECK_DIR/train-$mode" \
        > "$CHECK_DIR/train-$mode.log" 2>&1 || { tail -40 "$CHECK_DIR/train-$mode.log"; exit 1; }
    grep -E "step:[0-9]+ " "$CHECK_DIR/train-$mode.log" | sed -E 's/^.*(step:[0-9]+ )/\1/' | cut -d' ' -f1,5,6,8 | tail -2
    echo "ok $mode: lerobot-train ran 2 ACT steps"
done
echo "LEROBOT CHECK PASSED"
