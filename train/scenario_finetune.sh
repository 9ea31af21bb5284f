#!/usr/bin/env bash
# Fine-tune the shipped `ring6` on one flight-like condition of the scenario study (docs/scenarios.md,
# bench/scenario_study.py), then evaluate it on held-out episodes of that condition. Resumable step by
# step: a step whose output exists is skipped; an interrupted PPO run resumes from its run folder.
#
#   train/scenario_finetune.sh CONDITION [PPO_FRAMES] [EVAL_EPISODES]
#   train/scenario_finetune.sh daylight 600000 10
#
# The condition's EnvConfig fields come from the study's own table (bench/scenario_study.py
# --print-env-options), so a condition is defined once. Training: `ring6`'s slot network as the start
# (a new 2 x 256 value net, trained alone for its first 20 updates), Ring-6 and String-6 episodes
# (the study's two constellations, each satellite-episode weighted alike), 15 orbits, rate
# U[100, 1000]/h per episode, the learning rate on a line from 1e-4 to 1e-5 at PPO_FRAMES, 2 collector
# processes x 4 envs, 4,096-frame batches, 8 epochs of minibatch 512. The final checkpoint is the
# result (fixed in advance). Evaluation: the fine-tune, `ring6` and greedy on EVAL_EPISODES held-out
# episodes (seeds 900000..) of Ring-6 and of String-6 under the condition:
# docs/eval/ring6-CONDITION_heldout_{ring,string}6.json. Then, when it beats greedy on both and ring6
# summed over them, it ships as ring6-CONDITION (tipcue/policies/trained/: weights, cards).
set -euo pipefail
condition=$1; ppo_frames=${2:-600000}; eval_episodes=${3:-10}
py=${PYTHON:-python}
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
source train/recipe_steps.sh
words=$($py bench/scenario_study.py --print-env-options "$condition")
opt_args=()
for kv in $words; do opt_args+=(--env-option "$kv"); done
name=ring6-$condition
run=runs/$name-ft
mkdir -p runs docs/eval
ppo_step "$run" "$ppo_frames" --preset smoke --episode-orbits 15 --target-rate-per-hour none "${opt_args[@]}" \
    --env-mixture "constellation=ring,string n_satellites=6 rate=100-1000" --max-agents 6 \
    --policy-arch slots --hidden 64,64 --value-hidden 256,256 \
    --init-from tipcue/policies/trained/ring6.pt --value-warmup-updates 20 \
    --lr 1e-4 --lr-final 1e-5 --workers 2 --envs-per-worker 4 --frames-per-batch 4096 --epochs 8 --minibatch-size 512 \
    --checkpoint-every 20 --no-keep-checkpoints --no-save-env-state
for constellation in ring string; do
  eval_step "docs/eval/${name}_heldout_${constellation}6.json" --policies "checkpoint:$run/checkpoint.pt" ring6 greedy \
      --constellation "$constellation" --sats 6 --episode-orbits 15 --episodes "$eval_episodes" "${opt_args[@]}" \
      --first-seed 900000
done

# Ship it by name when it beats greedy under its condition on both constellations' held-out episodes
# and earns more than ring6 there (summed over both): a fine-tune no better than its start is not
# worth a name (its evaluations stay, and docs/scenarios.md reports it).
card=tipcue/policies/trained/$name.json
evals=(docs/eval/${name}_heldout_ring6.json docs/eval/${name}_heldout_string6.json)
if [ -f "$card" ]; then
  :
elif $py -c 'import json, sys
stats = [json.load(open(f))["summary"]["stats"] for f in sys.argv[2:]]
mine = "checkpoint:" + sys.argv[1]
above_greedy = all(s[mine]["share_of_reference_pct"] > 100.0 for s in stats)
above_base = sum(s[mine]["mean"] * s[mine]["n"] for s in stats) > sum(s["ring6"]["mean"] * s["ring6"]["n"] for s in stats)
sys.exit(not (above_greedy and above_base))' "$run/checkpoint.pt" "${evals[@]}"; then
  echo "[$(date -u +%T)] $name: above greedy on both and above ring6: shipping it as $name"
  $py train/export_policy.py --checkpoint "$run/checkpoint.pt" --name "$name" \
      --description "ring6 fine-tuned on the flight-like condition '$condition' ($words): docs/scenarios.md" \
      --evaluation "${evals[0]}" --evaluation "${evals[1]}" --extra "condition=$condition"
  $py train/model_card.py finetune --name "$name" --condition "$condition" --run "$run" \
      --evaluation "Ring-6=${evals[0]}" --evaluation "String-6=${evals[1]}" --out "tipcue/policies/trained/$name.md"
else
  echo "[$(date -u +%T)] $name: not above both greedy (each constellation) and ring6 (summed): not shipped"
fi
echo "[$(date -u +%T)] $name: done"
