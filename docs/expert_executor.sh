#!/bin/bash
# The program executor (issue 21; README: *Dispatcher programs*): behaviour cloning on the
# scripted expert's episodes alone, rendered through the dispatcher, no teacher or student
# rollouts. Every episode is collected with action noise 0.2 (DART: the expert corrects what
# the noise knocks off course) and rendered with the wrist camera beside the three fixed ones.
# Stage 1: single stacks (most of them on sets 1-3 and among four objects on sets 1-2, whose
# tall and sloped shapes an executor stacks worst), onto a tower, beside a tower and from
# released starts, on cubes and sets 1-5; the executor predicts each frame's next 10 actions
# (--chunk-size 10; README: *Action chunks*). Stage 2: the programs' own later calls by the
# expert (green onto the red-on-blue tower, green on magenta beside it, red-on-blue among four
# objects on sets 1-3) and 3000 steps on all. Stage 3: 8000 more steps on all.
# Collections and trainings resume with the commands' own --resume, which also refuses a
# WORKDIR made with other flags; a finished render is skipped when its marker holds its flags.
#
#   bash docs/expert_executor.sh [WORKDIR]      # from the repository root; WORKDIR: runs/expert
#   python bench/programs.py --policy scripted --policy checkpoint:WORKDIR/executor_long/last \
#       --programs triple-stack,two-towers --switch time --sets set1,set2,set3,set4,set5 --episodes 20
set -euo pipefail
ROOT=$(pwd)
DD=$ROOT/.venv/bin/de-distill
WORK=${1:-runs/expert}
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$WORK" && cd "$WORK"
SETS=cubes,set1,set2,set3,set4,set5
S15=set1,set2,set3,set4,set5
RENDER="--extra-cameras wrist"
BC="--batch-size 128 --eval-every 0 --no-final-eval"

stage() { echo "=== $(date +%T) $*"; }
col() { local out=$1; shift; $DD collect --out "$out" --teacher scripted --successful-only \
  --action-noise 0.2 --workers 2 --resume "$@"; }
ren() { [ "$(cat "$1_views.done" 2>/dev/null)" = "$RENDER" ] || {
  $DD render --input "$1_eps" --out "$1_views" $RENDER; echo "$RENDER" > "$1_views.done"; }; }
bc() { local out=$1; shift; $DD train --out "$out" $BC --resume "$@"; }

stage "collect: the expert's red-on-blue (the executor sees masks, so one pair serves all)"
col s13_eps --task red-on-blue --sets set1,set2,set3 --episodes 450 --seed 12000
col one_a_eps --task red-on-blue --sets $S15 --episodes 150 --seed 8000
col one_b_eps --task red-on-blue --sets $S15 --condition four-objects --episodes 100 --seed 9000
col cubes_eps --task red-on-blue --sets cubes --episodes 100 --seed 11000
col onto_eps --task red-on-blue --sets $SETS --stacked blue-on-green --episodes 150 --seed 3000
col beside_eps --task red-on-blue --sets $SETS --stacked green-on-magenta --condition four-objects --episodes 120 --seed 4000
col rel_a_eps --task red-on-blue --sets $SETS --stacked blue-on-green --released --episodes 200 --seed 5000
col rel_b_eps --task red-on-blue --sets $SETS --stacked green-on-magenta --condition four-objects --released --episodes 150 --seed 6000
col f16_eps --task red-on-blue --condition four-objects --sets set1,set2 --episodes 400 --seed 16000
stage render
for d in s13 one_a one_b cubes onto beside rel_a rel_b f16; do ren $d; done
D=(s13_views one_a_views one_b_views cubes_views onto_views beside_views rel_a_views rel_b_views f16_views)
stage "train: single stacks, towers and released starts"
bc executor --dataset "${D[@]}" --steps 8000 --chunk-size 10

stage "red-on-blue among four objects on sets 1-3, and the programs' later calls from released starts"
col four13_eps --task red-on-blue --condition four-objects --sets set1,set2,set3 --episodes 200 --seed 13000
col tri2_eps --stacked red-on-blue --task green-on-red --sets $S15 --released --episodes 200 --seed 14000
col tow2_eps --stacked red-on-blue --task green-on-magenta --condition four-objects --sets $S15 --released --episodes 150 --seed 15000
for d in four13 tri2 tow2; do ren $d; done
A=("${D[@]}" four13_views tri2_views tow2_views)
stage "train: the programs' calls"
bc executor_calls --dataset "${A[@]}" --init-from executor/last --lr 3e-4 --steps 3000
stage "train: longer on all"
bc executor_long --dataset "${A[@]}" --init-from executor_calls/last --lr 3e-4 --steps 8000
stage "done: $WORK/executor_long/last"
