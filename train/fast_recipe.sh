#!/usr/bin/env bash
# The 1-hour recipe (docs/training.md, "A policy in under an hour"): behaviour cloning of greedy from
# 20 teacher episodes (10 epochs), then PPO from the clone with the learning rate decaying linearly
# from 3e-4 to 1e-5 over PPO_FRAMES, 2 collector processes x 4 envs, 4,096-frame batches, 8 epochs of
# minibatch 512, then the evaluation of the final checkpoint on validation and held-out episodes.
# On Ring-6 on a 2-core machine: 110.2 % of greedy on the held-out episodes after 51.5 min of
# training (4.3 min cloning, 47.1 min PPO). Each step is skipped when its output exists; an interrupted
# PPO run resumes from its run folder (fresh episodes: its checkpoints hold no env states).
#
#   train/fast_recipe.sh NAME CONSTELLATION S [PPO_FRAMES] [EVAL_EPISODES]
#   train/fast_recipe.sh ring6-1h ring 6 2400000 10
#
# The slot network (64 x 64 scorer, 2 x 256 value net). Env: the defaults of tipcue.EnvConfig (the
# paper's configuration), 15-orbit episodes, rate U[100, 1000]/h per episode, free communication;
# ENV_OPTIONS="KEY=VALUE ..." adds EnvConfig fields. Teacher episodes seeds 10000.., validation
# seeds 800000.., held-out seeds 900000..
set -euo pipefail
name=$1; constellation=$2; sats=$3
ppo_frames=${4:-2400000}; eval_episodes=${5:-10}
py=${PYTHON:-python}
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
source train/recipe_steps.sh
env_args=(--constellation "$constellation" --n-satellites "$sats" --episode-orbits 15 --target-rate-per-hour none)
opt_args=()
for kv in ${ENV_OPTIONS:-}; do opt_args+=(--env-option "$kv"); done
env_args+=("${opt_args[@]}")
net_args=(--policy-arch slots --hidden 64,64 --value-hidden 256,256)
suffix=""
for kv in ${ENV_OPTIONS:-}; do suffix+="-${kv//=/_}"; done
teacher_data=runs/teacher-greedy-$constellation-$sats-20$suffix.npz
bc=runs/bc-fast-$name/checkpoint.pt
run=runs/$name-fast-ppo
mkdir -p runs docs/eval

clone_step "$bc" --preset smoke "${env_args[@]}" --teacher greedy --episodes 20 --epochs 10 --jobs 2 \
    --teacher-data "$teacher_data" "${net_args[@]}"
ppo_step "$run" "$ppo_frames" --preset smoke "${env_args[@]}" "${net_args[@]}" --init-from "$bc" \
    --lr 3e-4 --lr-final 1e-5 --workers 2 --envs-per-worker 4 --frames-per-batch 4096 --epochs 8 --minibatch-size 512 \
    --checkpoint-every 20 --keep-checkpoints --no-save-env-state
for split in validation:800000 heldout:900000; do
  eval_step "docs/eval/${name}_${split%%:*}.json" --policies "checkpoint:$run/checkpoint.pt" greedy scan-when-few \
      --constellation "$constellation" --sats "$sats" --episode-orbits 15 --episodes "$eval_episodes" "${opt_args[@]}" \
      --first-seed "${split##*:}"
done
echo "[$(date -u +%T)] $name: done"
