# smoke: `tacsim experiment run all --preset smoke` end to end in a test, in minutes on a 2-core CPU.
# It checks the plumbing (every stage, the cache, the write-ups), not the science: one demonstration
# per task, a few training steps, one short evaluation episode per cell.
preset: smoke
description: tiny everything, for the tests
seeds: 1
tasks: [tacsim/LightbulbScrewing-v0, tacsim/PlugInsertion-v0, tacsim/PegInHole-v0, tacsim/PegTransfer-v0,
        tacsim/PlateWiping-v0]
demos:
  episodes_per_task: 1
  seed: 0
  perturb: []
  dr: []
  camera_size: 32          # the factory's minimum (smaller H.264 videos are not reproducible)
  tactile_scale: 0.25      # 60 x 80 touch frames
  # Caps the experts at 150 steps and keeps what they did: the peg-in-hole (94 steps at seed 0, draw 0),
  # peg-transfer (77) and wiping (53) experts succeed; the lightbulb (~360 needed) and plug ones time
  # out and their episodes are stored flagged as failures, so every task has one episode for the
  # plumbing at 150 steps each (uncapped, the lightbulb's first draw takes 364).
  max_steps: 150
  keep_failures: true
  shard_size: 1
  workers: 2
cmp_corpus:
  source: demos
tactile_ae: {preset: smoke, steps: 4, seed: 0}
cmp: {preset: smoke, steps: 4, seed: 0, use_tactile_ae: true}
policy:
  preset: smoke
  steps: {default: 4}
  encoder_steps: 4           # the shared vla whose frozen prefix every method trains on (cached features)
eval:
  episodes: {default: 1}
  seed: 1000
  workers: 1
  max_steps: 6             # a few control steps: the episode fails, the records and tables are what is tested
  end_lost_part: true      # as the cpu preset: the option reaches the evaluator (6 steps never lose a part)
figures: {tsne_points: 60, tsne_iters: 100, tsne_seed: 0}
# Seconds per unit of work (demos and eval: per episode; trainings: per step; primitives: per t-SNE point).
estimates:
  demos: 30
  tactile-ae: 0.2
  cmp: 0.3
  policy: 1.0
  encoder: 1.0
  eval: 8
  primitives: 0.1
