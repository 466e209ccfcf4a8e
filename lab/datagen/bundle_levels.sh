#!/usr/bin/env bash
# Turns one training run into the committed D4RL-like files of an env:
#   data/policies/<env>-{random,medium,expert}.safetensors   (export_policies.py, checked vs SB3)
#   data/policies/<env>-medium-replay.npz                    (subsample of the run's recording)
#   data/<env>-mixed-{train,test}-v2.hdf5                    (generate.py --levels, verify.py)
# Needs both venvs (.venv-torch for the export check, .venv-datagen for the rest).
#
#   bash lab/datagen/bundle_levels.sh hopper runs/policies/hopper-ppo-s1 MEDIUM_STEP EXPERT_STEP
#
# The seeds and sizes are the recorded ones (generate.py BUNDLED_LEVELS); the eval JSON of
# each level (10 episodes, eval_policies.py) is stored in the policy file's metadata.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
ENV="$1" RUN="$2" MED="$3" EXP="$4"
T=.venv-torch/bin/python
D=.venv-datagen/bin/python
mkdir -p data/policies
umask 022
for lv in random:0 medium:$MED expert:$EXP; do
  level="${lv%%:*}" step="${lv##*:}"
  snap="$RUN/snap-$(printf %07d "$step").safetensors"
  [ "$step" = 0 ] && ev='{}' || ev="$($D lab/datagen/eval_policies.py --env "$ENV" --episodes 10 "$snap" 2>/dev/null | tail -1)"
  $T lab/datagen/export_policies.py --run "$RUN" --step "$step" --level "$level" \
     --out "data/policies/$ENV-$level.safetensors" --eval "$ev" 2>&1 | grep -v settotalmass
done
# the random level's return (export needs the file first)
ev="$($D lab/datagen/eval_policies.py --env "$ENV" --episodes 10 "data/policies/$ENV-random.safetensors" 2>/dev/null | tail -1)"
$T lab/datagen/export_policies.py --run "$RUN" --step 0 --level random \
   --out "data/policies/$ENV-random.safetensors" --eval "$ev" 2>&1 | grep -v settotalmass
read -r TRS TES <<<"$($D - "$ENV" <<'EOF'
import sys; sys.path.insert(0, "lab/datagen")
from generate import BUNDLED_LEVELS
d = {s: n for e, s, _, n in BUNDLED_LEVELS if e == sys.argv[1]}
print(-(-d["train"] // 4), -(-d["test"] // 4))
EOF
)"
$D lab/datagen/generate.py --env "$ENV" --make-replay "$RUN" --steps "$TRS" --test-steps "$TES" \
   --seed 7 --out "data/policies/$ENV-medium-replay.npz"
$D - "$ENV" <<'EOF' | while read -r cmd; do $D $cmd 2>&1 | grep -v settotalmass; done
import sys; sys.path.insert(0, "lab/datagen")
from generate import BUNDLED_LEVELS
for e, split, seed, n in BUNDLED_LEVELS:
    if e == sys.argv[1]:
        print(f"lab/datagen/generate.py --env {e} --levels random,medium,expert,medium-replay "
              f"--split {split} --seed {seed} --steps {n} --out data/{e}-mixed-{split}-v2.hdf5")
EOF
chmod 644 data/policies/"$ENV"-*
$D lab/datagen/verify.py "data/$ENV-mixed-train-v2.hdf5" "data/$ENV-mixed-test-v2.hdf5"
