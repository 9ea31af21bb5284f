# The steps the recipe scripts share (sourced by train/paper_recipe.sh, train/fast_recipe.sh and
# train/scenario_finetune.sh, not run alone). Each step is skipped when its output exists, so a recipe
# run again after an interruption goes on where it stopped; an interrupted PPO run resumes from its
# run folder (fresh episodes: the recipes' checkpoints hold no env states). $py is the Python to use.

# clone_step OUT BC_ARGS...: behaviour cloning (train/bc.py BC_ARGS --out OUT) unless OUT exists.
clone_step() {
  local out=$1; shift
  if [ ! -f "$out" ]; then
    echo "[$(date -u +%T)] behaviour cloning into $out"
    $py train/bc.py "$@" --out "$out"
  fi
}

# ppo_step RUN FRAMES PPO_ARGS...: PPO into run folder RUN up to FRAMES env steps: nothing when
# RUN/done exists, a resume when RUN/checkpoint.pt does, else a new run with PPO_ARGS; RUN/done after.
ppo_step() {
  local run=$1 frames=$2; shift 2
  if [ -f "$run/done" ]; then
    return 0
  elif [ -f "$run/checkpoint.pt" ]; then
    echo "[$(date -u +%T)] resuming PPO from $run"
    $py train/ppo.py --resume "$run" --total-frames "$frames" --no-progress --eval-episodes 0
  else
    echo "[$(date -u +%T)] PPO into $run ($frames frames)"
    $py train/ppo.py "$@" --total-frames "$frames" --no-progress --eval-episodes 0 --run-dir "$run"
  fi
  touch "$run/done"
}

# eval_step OUT EVALUATE_ARGS...: train/evaluate.py EVALUATE_ARGS --jobs 2 --out OUT unless OUT exists.
eval_step() {
  local out=$1; shift
  if [ ! -f "$out" ]; then
    echo "[$(date -u +%T)] evaluation into $out"
    $py train/evaluate.py "$@" --jobs 2 --out "$out"
  fi
}
