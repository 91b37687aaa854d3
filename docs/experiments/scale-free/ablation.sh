#!/usr/bin/env bash
# Issue 16's ablation of the default: each component of the scale-free rule set back to the paper's
# value, one at a time, 5 seeds on point_mass-easy (20K) and cartpole-balance (15K), evaluation every
# 2500 steps, two runs at once. Rerunning resumes (finished runs are skipped, stopped ones resume
# from their checkpoints). Usage: ablation.sh OUT_DIR [LEARNER] (default: target/release/learner).
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=${1:?usage: ablation.sh OUT_DIR [LEARNER]}
learner=${2:-target/release/learner}
domain=180
for component in expert_error_units=raw policy_loss_scale=raw expert_pull=raw \
  disagreement=max model_batches=shared; do
  name=${component/=/-}
  for task in point_mass-easy:20000 cartpole-balance:15000; do
    nice -n 5 .venv/bin/python tests/bench/learning_benchmark.py "${task%%:*}" --algos sac_eo \
      --seeds 0,1,2,3,4 --steps "${task##*:}" --eval-interval 2500 --jobs 2 \
      --first-domain "$domain" -p "sac.${component/=/:=}" --runs "$out/$name/runs" \
      --results "$out/$name/results" --learner "$learner" --no-report
    domain=$((domain + 2))
  done
done
