#!/usr/bin/env bash
# The shipped paper policies' recipe, one policy per call, resumable step by step:
#   behaviour cloning of greedy -> PPO fine-tuning -> held-out evaluation -> export.
# A step whose output exists is skipped; an interrupted PPO run resumes from its run folder.
#
#   train/paper_recipe.sh NAME CONSTELLATION S [BC_EPISODES] [PPO_FRAMES] [EVAL_EPISODES]
#   train/paper_recipe.sh string6 string 6 20 150000 8
#   ENV_OPTIONS="observation=plus" train/paper_recipe.sh ring6-plus ring 6 30 300000 10   # extra EnvConfig fields
#   NET_ARGS="--policy-arch slots --hidden 64,64 --value-hidden 256,256" train/paper_recipe.sh ring6 ring 6 30 1000000 10
#
# NET_ARGS (the networks, for cloning and PPO alike) defaults to the smoke preset's 2 x 256 MLPs. The
# teacher's episodes are kept in runs/teacher-greedy-CONSTELLATION-S-EPISODES[-OPTIONS].npz and reused
# by any later call with the same env.
# Env: the defaults of tipcue.EnvConfig (the paper's configuration), 15-orbit episodes, rate
# U[100, 1000]/h per episode, free communication; networks 2 x 256 (the smoke preset's PPO).
# Held-out evaluation seeds 900000.. (training uses the run's seed 0 streams and 10000..).
set -euo pipefail
name=$1; constellation=$2; sats=$3
bc_episodes=${4:-20}; ppo_frames=${5:-150000}; eval_episodes=${6:-8}
py=${PYTHON:-python}
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
source train/recipe_steps.sh
env_args=(--constellation "$constellation" --n-satellites "$sats" --episode-orbits 15 --target-rate-per-hour none)
opt_args=()
for kv in ${ENV_OPTIONS:-}; do opt_args+=(--env-option "$kv"); done
env_args+=("${opt_args[@]}")
net_args=(${NET_ARGS:-})
suffix=""
for kv in ${ENV_OPTIONS:-}; do suffix+="-${kv//=/_}"; done
teacher_data=runs/teacher-greedy-$constellation-$sats-$bc_episodes$suffix.npz
bc=runs/bc-greedy-$name/checkpoint.pt
run=runs/$name-bc-ppo
mkdir -p runs docs/eval

clone_step "$bc" --preset smoke "${env_args[@]}" --teacher greedy --episodes "$bc_episodes" --epochs 30 --jobs 2 \
    --teacher-data "$teacher_data" "${net_args[@]}"
# one env per collector, as the shipped policies' runs collected (the smoke preset's default is now 4)
ppo_step "$run" "$ppo_frames" --preset smoke "${env_args[@]}" "${net_args[@]}" --init-from "$bc" --lr 1e-4 \
    --envs-per-worker 1 --keep-checkpoints
eval_step "docs/eval/${name}_heldout.json" --policies "checkpoint:$run/checkpoint.pt" "checkpoint:$bc" greedy scan-when-few random \
    --constellation "$constellation" --sats "$sats" --episode-orbits 15 --episodes "$eval_episodes" "${opt_args[@]}" \
    --first-seed 900000
echo "[$(date -u +%T)] $name: done"
