# cpu: `all` with one seed on the 2-core machine without GPU in about 2.7 hours, at a narrowed placement.
#
# Why the placement is narrowed (placement_scale 0.1, docs/tasks.md; results/PILOTS.md "Placement pilot"): at the
# tasks' own spread (targets over +-3-4 cm and +-20 deg, the hand starting +-4 cm off them) a policy trained
# here never got near the target: a one-seed pilot of the old preset (2026-12-15) was 0/10 in every cell,
# and one task at 5x the demonstrations and 3.75x the steps (bench/pilot_cpu_sizing.sh) got vla to 1/20
# PegInHole with a median closest approach of 17.6 mm: the fixed cameras see 6.4 mm a pixel at 80 px. At a
# tenth of the spread (targets within +-3-4 mm, +-2 deg; the grasp offsets keep their full spread) the same
# policy family reaches the contact phase, where touch can matter: PegInHole, 40 demonstrations, 1500 steps
# (bench/pilot_placement.sh): vla 3/20 success, 12/20 aligned, restacvla 4/20 and 10/20, median closest
# approach 0.4-0.5 mm. The paper's numbers beside the cells come from its own (real) placements.
#
# Second edition (issues 30 and 31, 2026-12-24): 30 nominal demonstrations a task; the tactile AE and the CMP
# pre-train on a randomized cmp-mode corpus of their own (cmp_corpus below, 20 a task); one shared end-to-end `vla` (the
# encoder stage, 2000 steps) whose frozen prefix every method trains on, from cached features, 5000 steps each
# (6.25x the first edition's 800; every table also gets the scripted expert's reference row). Sized from the
# first 16 stages of a seed at 8000 steps (all-v4, 2026-12-24 09:51-11:01 UTC, nothing beside it but a few
# minutes of tests and profiles during the demos and encoder): demos 7.1 min (150 kept), encoder 10.9 min
# (0.32 s a step), policies 0.045 (`vla`), 0.070 (`dp`) and 0.089 s a step (`vla-tresnet`) plus a prefix cache
# of 27-101 s, i.e. 7.6, 10.1 and 14.0 min at 8000 steps; evaluations 6.4 min for `vla`'s five cells and 10.5
# for `dp`'s (policies that act run longer episodes than the first edition's). At 8000 steps a seed projects to
# ~2.95 h; every 1000 steps fewer saves ~8 min (the eight methods' seconds a step sum to 0.47), so 6000 gives
# ~2.75 h (a restart at 6000 measured its first `vla` and evaluations: all-v5) and 5000 ~2.6 h. At 5000 the
# seed's first 14 stages (all-v6, 11:36-12:17 UTC) ran 10-40 % slower than those rates (the machine's speed that
# hour: the test suite took 1.6x its usual time too), and the folder's own rates then projected ~3.0 h. The learning
# curve says little is lost: a frozen-prefix `vla` on PegInHole fitted
# and inserted the same from 2500 to 10 000 steps (BENCHMARKS "Learning curve"). Earlier, at 20 demos (all-v2):
# demos 4.4 min for 102 draws, encoder 8.7 min, `vla` 6.7 min, its five evaluations 7.5 min.
#
# First edition (2026-12-21, results/cpu/; RESULTS.md): 20 demos a task, the CMP on them, 800 policy steps end to
# end; 2.53 h for 58 stages, nothing beside it:
#   demos 11.8 min; tactile AE and CMP 3.2 min each; 8 policies 64.4 min (0.55-0.65 s a step, 2 threads);
#   46 evaluations, 10 episodes per cell, 2 workers, 67.1 min (LightbulbScrewing 3.1-4.8 min a cell, the others
#   0.5-1.7 min; cameras rendered only where the policy reads them); primitives 1.8 min.
# --seeds N adds N - 1 more policy trainings and evaluations per method (about 2.2 h a seed), nothing else;
# a seed in a fresh folder (`--first-seed 1 --seeds 1`) rebuilds the corpora too (about 2.5 h).
preset: cpu
description: this 2-core machine, one seed of `all` in about 2.6-3.0 hours (projected from measured partial seeds at two machine speeds; the first edition measured 2.53 h), placements narrowed to a tenth, the CMP pre-trained on a randomized corpus
seeds: 1
placement_scale: 0.1         # every corpus and evaluation; see the header
tasks: [tacsim/LightbulbScrewing-v0, tacsim/PlugInsertion-v0, tacsim/PegInHole-v0, tacsim/PegTransfer-v0,
        tacsim/PlateWiping-v0]
demos:
  episodes_per_task: 30      # issue 31: 20 in the first edition
  seed: 0
  perturb: []                # the perturbations are Table III's tests, not training data
  dr: []
  camera_size: 80            # the cpu policies' image size (policy.family.config.obs_preset("cpu"))
  tactile_scale: 0.5         # 120 x 160 touch frames, resized to the cpu tactile AE's 64 x 80
  shard_size: 2
  workers: 2
cmp_corpus:
  # Issue 31: the tactile AE and the CMP pre-train on a randomized corpus of their own, as the paper's
  # multi-task interaction data (perturbed grasps; visual, physical and tactile randomization; failed
  # expert episodes kept, flagged: they are contact data too); the demonstrations stay nominal. The wrist
  # view only (the cpu CMP's), at the demos' touch size, so the AE's input matches what the policies see.
  source: generate
  corpus:
    episodes_per_task: 20    # ~10 min with 2 workers (projected); 30 would push a seed past 2.7 h
    seed: 1
    mode: cmp
    views: [wrist]
    perturb: [grasp]
    dr: [visual, physics, tactile]
    camera_size: 80
    tactile_scale: 0.5
    keep_failures: true
    shard_size: 3
    workers: 2
tactile_ae: {preset: cpu, steps: 600, seed: 0}
cmp: {preset: cpu, steps: 600, seed: 0, use_tactile_ae: true}
policy:
  preset: cpu
  # Issue 30: one shared `vla` trained end to end (the encoder stage), then every method on its frozen prefix,
  # on cached features. Measured on one core beside one other job (bench/bench_frozen_prefix.py, BENCHMARKS
  # "Frozen prefix", 2026-12-24): 0.27-0.30 s a step end to end, 0.055-0.088 s on the frozen prefix
  # (vla-tresnet the slowest: its T-ResNet still trains). That 3.3-4.9x is what bounds the steps: 10x the first
  # edition's 800 (8000) projects a seed to ~2.95 h (header), so 5000 (6.25x).
  encoder_steps: 2000
  steps: {default: 5000}
  action_space: target-tcp   # results/PILOTS.md "Interface pilot": relative and absolute targets measure the same
  threads: 1                 # two trainings side by side (experiments.lanes), 1 thread each: on the frozen
                             # prefix (all-v6's corpus and encoder, PegInHole, 400 steps, idle, 2026-12-24 14:17 UTC)
                             # `vla` 0.058 s a step with 2 threads alone, 0.085 with 1 alone, 0.085 and 0.093 as a
                             # pair (1.25x the throughput of one 2-thread run); `dp` 0.088, 0.097, 0.097 and 0.096
                             # (1.82x). A training with nothing to pair with (the encoder) gets both threads, and
                             # two start at once only where their recorded memory peaks fit (a `vla`-family one
                             # peaks at 7.0 GiB of the 23.5, a `dp` one at 3.2: experiments.lanes.MemoryBudget).
eval:
  episodes: {default: 10}
  seed: 1000
  workers: 2
  # An episode whose part is lost (the gel off it for the task's lost_part_steps: 20, the lightbulb 140) ends
  # there as dropped_part. In the second edition's records (all-v6, run without it; `python
  # bench/cpu_run_details.py lost RUN_DIR`) 20-25 % of a seed's evaluation workers' time came after that point
  # (26-35 worker-min at a uniform cost per step), and no success came back from so long a gap. Measured
  # alternating (BENCHMARKS "Ending lost episodes"): lightbulb evaluations 1.44-1.56x faster, PegTransfer
  # 1.50-1.71x, the same successes; seed 2 would have taken 11.6-13.6 min less.
  end_lost_part: true
figures: {tsne_points: 1000, tsne_iters: 500, tsne_seed: 0}
# Seconds per unit (demos and eval: per episode, with the workers above; trainings: per step;
# primitives: per t-SNE point), projected from the measurements above; `tacsim experiment status`
# replaces them by the folder's own timings as stages finish.
estimates:
  demos: 2.84                # 426 s for 150 kept (2026-12-24, all-v4 seed 0; the numbers below too)
  cmp-corpus: 4.0            # projected: cmp mode ~50 frames/s on 2 workers; a grasp-perturbed bulb that fails runs 600 frames
  tactile-ae: 0.32
  cmp: 0.32
  encoder: 0.33              # 654 s for 2000 steps
  policy: {default: 0.053, dp: 0.079, dp-restac: 0.079, vla-tresnet: 0.105}  # s a step, prefix cache included
  eval:                      # per episode with 2 workers, cameras rendered where the policy reads them
    tacsim/LightbulbScrewing-v0: 24    # vla 22.6, dp 32.8, vla-tresnet 17.6 s
    tacsim/PlugInsertion-v0: 11        # vla 7.5, dp 14.6
    tacsim/PegInHole-v0: 5             # vla 4.0, dp 6.0
    tacsim/PegTransfer-v0: 4.3         # vla 3.0, dp 5.6
    tacsim/PlateWiping-v0: 2.8         # vla 1.4, dp 4.1
    expert: 3                # the reference rows (no cameras, no touch; 2026-12-24, one worker beside a run: 3.0
                             # s an episode PegInHole, 8.0 LightbulbScrewing)
  primitives: 0.11
