# paper: the paper's sizes, for a GPU machine (hours). 100 demonstrations per task; trials per
# task as the paper: lightbulb 25, plug 25, peg-in-hole 15, peg transfer 15, plate wiping 15 (the same
# counts for the Table III cell of each task). Model sizes: the `paper` presets of policy/pretrain/config.py
# (tactile AE at 128 x 160, CMP over the three views at 224 px) and of the policies.
preset: paper
description: the paper's sizes (GPU)
seeds: 3
tasks: [tacsim/LightbulbScrewing-v0, tacsim/PlugInsertion-v0, tacsim/PegInHole-v0, tacsim/PegTransfer-v0,
        tacsim/PlateWiping-v0]
demos:
  episodes_per_task: 100     # kept demonstrations (the factory replaces failed expert draws)
  seed: 0
  perturb: []                # perturbations are the robustness tests' (Table III), not in training
  dr: [visual, physics, tactile]
  camera_size: 224
  tactile_scale: 1.0
  shard_size: 4
  workers: 8
cmp_corpus:
  source: generate           # the CMP pre-trains on a corpus of its own: all three views, every randomization
  corpus:
    episodes_per_task: 200
    seed: 1
    mode: cmp
    views: [base, side, wrist]
    perturb: [grasp]
    dr: [visual, physics, tactile]
    camera_size: 224
    tactile_scale: 1.0
    shard_size: 4
    workers: 8
tactile_ae: {preset: paper, seed: 0}
cmp: {preset: paper, seed: 0, use_tactile_ae: true}
policy:
  preset: paper
  steps: {}                  # the policy preset's
eval:
  episodes:
    tacsim/LightbulbScrewing-v0: 25
    tacsim/PlugInsertion-v0: 25
    tacsim/PegInHole-v0: 15
    tacsim/PegTransfer-v0: 15
    tacsim/PlateWiping-v0: 15
  seed: 1000
  workers: 8
  end_lost_part: true        # as cpu.yaml: a lost part ends its episode as dropped_part
figures: {tsne_points: 3000, tsne_iters: 1000, tsne_seed: 0}
# Not measured on a GPU machine (none was used); status falls back on these until the folder has timings.
estimates: {}
