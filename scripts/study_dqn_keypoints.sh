#!/usr/bin/env bash
# The DQN study of BENCHMARKS.md ("The study with the keypoint DQN"), one run at a time with
# the whole machine: each arm and seed trains for 20 minutes of wall clock (`timeout 1200`),
# then the newest checkpoint written inside those 20 minutes is evaluated greedily on every
# domain with the same 100 episode seeds. `reach study` does the same with a fixed step
# count instead of a time limit; this script is how the recorded figures were made (their
# runs are named dqn-kp-whole-synth-sS, dqn-kp-whole-sS and dqn-kp-whole-rand-sS there).
# Needs `reach` on PATH (e.g. `. .venv/bin/activate`).
#
#   scripts/study_dqn_keypoints.sh [RUNS_DIR]      (default runs/; about 3 h 15 min on 2 cores)
#   reach report RUNS_DIR/dqn-kp-*/study_*.json --out study-report/
#
# Environment: ARMS (training domains, default "synthetic sim randomized"), SEEDS (default
# "0 1 2"), and for a variant EXTRA (more `reach train` flags) with TAG (appended to the run
# names), e.g. the auxiliary localization loss of BENCHMARKS.md:
#   ARMS=randomized TAG=-aux10 EXTRA="--dqn.aux-weight 10" scripts/study_dqn_keypoints.sh
set -euo pipefail
runs=${1:-runs}
arms=${ARMS:-synthetic sim randomized}
seeds=${SEEDS:-0 1 2}
tag=${TAG:-}
extra=${EXTRA:-}
if [ -n "$extra" ] && [ -z "$tag" ]; then
    echo "EXTRA flags need a TAG, so that the variant's runs do not take the plain runs' names" >&2
    exit 2
fi
domains=synthetic,sim,realistic,readings:realistic,randomized,dim-room,moved-camera
noise=readings:realistic:0.01,readings:realistic:0.03,readings:realistic:0.1

newest() { ls -v "$1"/checkpoints/step_*.pt | tail -1; }

for arm in $arms; do
    for seed in $seeds; do
        run=$runs/dqn-kp-$arm$tag-s$seed
        if [ -d "$run" ] && [ ! -e "$run/.trained-20min" ]; then
            # a run cut off inside its 20 minutes: resuming it would give it more wall clock
            echo "$run: its 20 minutes of training did not finish; move it away to train it again" >&2
            exit 1
        fi
        if [ ! -d "$run" ]; then
            # exit 124 is the 20-minute limit, the expected way out
            timeout 1200 reach train --task reach-3dof --agent dqn --domain $arm --reward progress \
                --steps 360000 --eval-every 60000 --eval-episodes 50 --checkpoint-every 10000 \
                --keep-checkpoints 100 --seed $seed --dqn.encoder keypoints $extra --out "$run" || [ $? -eq 124 ]
            touch "$run/.trained-20min"
        fi
        ck=$(newest "$run")
        k=$(basename "$ck" .pt); k=${k#step_}
        reach eval "$run" --checkpoint "$ck" --domains $domains --episodes 100 --seed 0 \
            --workers 2 --out "$run/study_$((k / 1000))k.json"
        if [ $arm = synthetic ]; then
            reach eval "$run" --checkpoint "$ck" --domains $noise --episodes 100 --seed 0 \
                --workers 2 --out "$run/noise_$((k / 1000))k.json"
        fi
    done
done
