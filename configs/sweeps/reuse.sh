#!/usr/bin/env bash
# The reuse experiment of docs/reproduction/reuse.md, on navigation2d-4 (configs/nav2d_4.toml),
# every run 1.5e4 env steps in process (--actors 0: deterministic) on one learner thread, in f32
# (the precision its runs were made in, so that a run added later compares with them):
#   1. HIUSAC-2 on the compound goal (-2, -2), seeds 610-1010: the sources (first-sSEED);
#   2. for each other corner (2, 2) "pp", (2, -2) "pm", (-2, 2) "mp" and each seed: from
#      scratch, and reusing that seed's first training frozen and fine-tuned ([reuse]);
#   3. the frozen reuse again without the 1000 uniformly random first steps
#      (train.random_steps = 0): the composed policy explores from the first step;
#   4. that reuse with 2 gradient steps per env step (train.gradient_steps_per_env_step = 2;
#      only the compound parts train), and from scratch at 2 as its like-for-like baseline.
# Usage, from the repository root: configs/sweeps/reuse.sh OUT [HIU]
#   (HIU: the hiu binary, default target/release/hiu; copy it outside the tree for long runs.)
# Finished runs (final_eval.txt written) are skipped; an unfinished one starts again.
set -euo pipefail
out=$(realpath -m "$1")
hiu=${2:-target/release/hiu}
seeds="610 710 810 910 1010"
mkdir -p "$out/configs"

# config NAME GOAL [FROM FREEZE]: configs/nav2d_4.toml at GOAL, reusing FROM if given;
# RANDOM_STEPS and UTD (environment variables) replace train.random_steps and
# train.gradient_steps_per_env_step if set.
config() {
  local file=$out/configs/$1.toml
  sed -e "s/compound_goal = \[-2.0, -2.0\]/compound_goal = $2/" \
      -e "s/learner_threads = 2 /learner_threads = 1 /" \
      -e "s/random_steps = 1000 /random_steps = ${RANDOM_STEPS:-1000} /" \
      -e "s/^gradient_steps_per_env_step = 1$/gradient_steps_per_env_step = ${UTD:-1}/" \
      -e "s/^precision = \"auto\"/precision = \"f32\"/" \
      configs/nav2d_4.toml > "$file"
  if [ $# -eq 4 ]; then
    printf '\n[reuse]\nfrom = "%s"\nfreeze = %s\n' "$3" "$4" >> "$file"
  fi
  echo "$file"
}

# train NAME CONFIG SEED
train() {
  local dir=$out/$1
  [ -f "$dir/final_eval.txt" ] && return
  rm -rf "$dir"
  "$hiu" train --quiet --actors 0 --steps 15000 --seed "$3" --config "$2" --run-dir "$dir" >/dev/null
  echo "$(date +%T) done $1"
}

for seed in $seeds; do
  train "first-s$seed" "$(config first "[-2.0, -2.0]")" "$seed"
done
for corner in "pp [2.0, 2.0]" "pm [2.0, -2.0]" "mp [-2.0, 2.0]"; do
  name=${corner%% *}
  goal=${corner#* }
  for seed in $seeds; do
    source=$out/first-s$seed
    train "$name-scratch-s$seed" "$(config "$name-scratch" "$goal")" "$seed"
    train "$name-frozen-s$seed" "$(config "$name-frozen-s$seed" "$goal" "$source" true)" "$seed"
    train "$name-fine-s$seed" "$(config "$name-fine-s$seed" "$goal" "$source" false)" "$seed"
  done
done
for corner in "pp [2.0, 2.0]" "pm [2.0, -2.0]" "mp [-2.0, 2.0]"; do
  name=${corner%% *}
  goal=${corner#* }
  for seed in $seeds; do
    config=$(RANDOM_STEPS=0 config "$name-frozen-r0-s$seed" "$goal" "$out/first-s$seed" true)
    train "$name-frozen-r0-s$seed" "$config" "$seed"
  done
done
for corner in "pp [2.0, 2.0]" "pm [2.0, -2.0]" "mp [-2.0, 2.0]"; do
  name=${corner%% *}
  goal=${corner#* }
  for seed in $seeds; do
    config=$(RANDOM_STEPS=0 UTD=2 config "$name-frozen-r0-utd2-s$seed" "$goal" "$out/first-s$seed" true)
    train "$name-frozen-r0-utd2-s$seed" "$config" "$seed"
    config=$(UTD=2 config "$name-scratch-utd2" "$goal")
    train "$name-scratch-utd2-s$seed" "$config" "$seed"
  done
done
echo "all runs finished"
