# cpu: `all` with one seed on the 2-core machine without GPU in about 3 hours (projected; a one-seed
# pilot ran part of it on 2026-12-15, RESULTS.md: its stage costs match the projection below, and every
# closed-loop cell it ran was 0/10, so at these sizes the tables do not separate methods; a deeper one-task
# pilot on 2026-12-20, bench/pilot_cpu_sizing.sh, got vla to 1/20 on PegInHole with 100 demos and 3000 steps). --seeds N adds N - 1
# more policy trainings and evaluations per method (about 2.1 h a seed), nothing else.
#
# Projected wall time of `all`, one seed, idle machine (CPU seconds measured 2026-12-15 on this VM
# while it was loaded 7-11; single-threaded work takes about its CPU time when the machine is idle):
#   demos      20 kept per task x 5 tasks, 2 workers  ~13 min  (expert episodes ~67 CPU-s a round of 5 tasks;
#              failed draws are replaced: 0-4 % nominal failures (README "Tasks") add ~1 min)
#   tactile AE + CMP, 600 steps each                  ~6 min   (<= 0.25 CPU-s a step, frozen AE)
#   8 policies x 800 steps, 2 threads                 ~45 min  (0.49-0.58 CPU-s a step + ~8 s set-up with 1
#              thread; 2 threads: 0.26 s a step against 0.43 s for vla, lightly loaded)
#   46 evaluations, 10 episodes per cell, 2 workers   ~82 min  (worst case: every episode runs to its step limit;
#              each evaluation starts 2 worker processes: ~35 CPU-s, ~20 s, measured)
#   primitives (CMP over the corpus, t-SNE of 1000)   ~2 min
#   total                                             ~2.5 h
preset: cpu
description: this 2-core machine, one seed of `all` in about 3 hours
seeds: 1
tasks: [tacsim/LightbulbScrewing-v0, tacsim/PlugInsertion-v0, tacsim/PegInHole-v0, tacsim/PegTransfer-v0,
        tacsim/PlateWiping-v0]
demos:
  episodes_per_task: 20
  seed: 0
  perturb: []                # the perturbations are Table III's tests, not training data
  dr: []
  camera_size: 80            # the cpu policies' image size (policy_config.obs_preset("cpu"))
  tactile_scale: 0.5         # 120 x 160 touch frames, resized to the cpu tactile AE's 64 x 80
  shard_size: 2
  workers: 2
cmp_corpus:
  source: demos              # no separate pre-training corpus at this size
tactile_ae: {preset: cpu, steps: 600, seed: 0}
cmp: {preset: cpu, steps: 600, seed: 0, use_tactile_ae: true}
policy:
  preset: cpu
  steps: {default: 800}
  threads: 2                 # 0.26 s a step with 2 threads against 0.43 with 1 (vla, lightly loaded VM); a
                             # busy machine makes 2 threads slower (0.87 once): use 1 beside other work
eval:
  episodes: {default: 10}
  seed: 1000
  workers: 2
figures: {tsne_points: 1000, tsne_iters: 500, tsne_seed: 0}
# Seconds per unit (demos and eval: per episode, with the workers above; trainings: per step;
# primitives: per t-SNE point), projected from the measurements above; `tacsim experiment status`
# replaces them by the folder's own timings as stages finish.
estimates:
  demos: 7.5
  tactile-ae: 0.3
  cmp: 0.3
  policy: {default: 0.4, dp: 0.45, dp-restac: 0.45}
  eval:
    tacsim/LightbulbScrewing-v0: 29
    tacsim/PlugInsertion-v0: 11.5
    tacsim/PegInHole-v0: 6
    tacsim/PegTransfer-v0: 7
    tacsim/PlateWiping-v0: 7.5
  primitives: 0.12
