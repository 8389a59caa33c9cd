# cpu: `all` with one seed on the 2-core machine without GPU in about 3 hours, at a narrowed placement.
#
# Why the placement is narrowed (placement_scale 0.1, docs/tasks.md; RESULTS.md "Placement pilot"): at the
# tasks' own spread (targets over +-3-4 cm and +-20 deg, the hand starting +-4 cm off them) a policy trained
# here never got near the target: a one-seed pilot of the old preset (2026-12-15) was 0/10 in every cell,
# and one task at 5x the demonstrations and 3.75x the steps (bench/pilot_cpu_sizing.sh) got vla to 1/20
# PegInHole with a median closest approach of 17.6 mm: the fixed cameras see 6.4 mm a pixel at 80 px. At a
# tenth of the spread (targets within +-3-4 mm, +-2 deg; the grasp offsets keep their full spread) the same
# policy family reaches the contact phase, where touch can matter: PegInHole, 40 demonstrations, 1500 steps
# (bench/pilot_placement.sh): vla 3/20 success, 12/20 aligned, restacvla 4/20 and 10/20, median closest
# approach 0.4-0.5 mm. The paper's numbers beside the cells come from its own (real) placements.
#
# Projected wall time of `all`, one seed, idle machine (measured on this VM; BENCHMARKS.md, RESULTS.md):
#   demos      20 kept per task x 5 tasks, 2 workers  ~13-15 min (1910 s under load 3-4 at placement 0.1,
#              2026-12-20; the experts kept 100 of 102 draws: PlugInsertion 2 timeouts)
#   tactile AE + CMP, 600 steps each                  ~6 min   (<= 0.25 CPU-s a step, frozen AE)
#   8 policies x 1500 steps, 2 threads                ~85 min  (0.26-0.42 s a step idle; 0.8-1.4 s beside
#              other jobs; ~8 s set-up)
#   46 evaluations, 10 episodes per cell, 2 workers   <= 82 min (worst case: every episode runs to its step
#              limit; one warm worker pool for the run)
#   primitives (CMP over the corpus, t-SNE of 1000)   ~2 min
#   total                                             ~3.1 h
# --seeds N adds N - 1 more policy trainings and evaluations per method (about 2.8 h a seed), nothing else.
preset: cpu
description: this 2-core machine, one seed of `all` in about 3 hours, placements narrowed to a tenth
seeds: 1
placement_scale: 0.1         # every corpus and evaluation; see the header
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
  steps: {default: 1500}     # the placement pilot's (one task: 1500 steps over 40 demonstrations)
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
