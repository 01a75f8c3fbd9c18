#!/bin/bash
# The program-aware executor of the README's "Dispatcher programs" (issue 21), from a finished
# `make demo`: switch-point episodes of the teacher and of the scripted expert, rendered
# through the dispatcher, and behaviour cloning in rounds from the demo student's weights, each
# round on the demo's views and every earlier round's episodes (`train --dataset A B ...`: as
# on their merge, bit for bit, without writing it). Every finished stage is skipped on a re-run.
#
#   bash docs/program_rounds.sh [WORKDIR]      # from the repository root; WORKDIR: runs/programs
#   python bench/programs.py --policy checkpoint:WORKDIR/student_r5c/last --episodes 50
set -euo pipefail
ROOT=$(pwd)
DD=$ROOT/.venv/bin/de-distill
DEMO=$ROOT/outputs/demo
WORK=${1:-runs/programs}
export MUJOCO_GL=${MUJOCO_GL:-egl}
test -e "$DEMO/student/best" || { echo "error: $DEMO/student/best not found; run make demo first"; exit 2; }
mkdir -p "$WORK" && cd "$WORK"
SETS=cubes,set1,set2,set3,set4,set5
S15=set1,set2,set3,set4,set5
BC="--batch-size 128 --lr 3e-4 --eval-every 0 --no-final-eval"

stage() { echo "=== $(date +%T) $*"; }
col() { local out=$1; shift; [ -e "$out.done" ] || { $DD collect --out "$out" --successful-only --workers 2 "$@"; touch "$out.done"; }; }
ren() { [ -e "$2.done" ] || { $DD render --input "$1" --out "$2"; touch "$2.done"; }; }
bc() { local out=$1; shift; [ -e "$out.done" ] || { $DD train --out "$out" $BC "$@"; touch "$out.done"; }; }

stage "round 0: the red-on-blue teacher onto a tower (hindsight)"
col tower_eps --teacher pretrained --stacked blue-on-green --task red-on-blue --sets cubes --episodes 100
ren tower_eps tower_views
A=("$DEMO/teacher_views" tower_views)
bc student_towers --dataset "${A[@]}" --init-from "$DEMO/student/best" --steps 2000

stage "round 1: the scripted expert onto a tower (privileged)"
col sx1_eps --teacher scripted --stacked blue-on-green --task red-on-blue --sets cubes --episodes 100 --seed 2000
ren sx1_eps sx1_views
B=("${A[@]}" sx1_views)
bc student_sx1 --dataset "${B[@]}" --init-from student_towers/last --steps 1500

stage "round 2: the expert onto a tower on every set, and beside a tower"
col sx2a_eps --teacher scripted --stacked blue-on-green --task red-on-blue --sets $SETS --episodes 150 --seed 3000
col sx2b_eps --teacher scripted --stacked green-on-magenta --task red-on-blue --condition four-objects --sets $SETS --episodes 120 --seed 4000
ren sx2a_eps sx2a_views
ren sx2b_eps sx2b_views
C=("${B[@]}" sx2a_views sx2b_views)
bc student_sx2 --dataset "${C[@]}" --init-from student_sx1/last --steps 1500

stage "round 4: the expert from released starts (onto / beside a tower) and single stacks on sets 1-5"
col rel_a_eps --teacher scripted --stacked blue-on-green --task red-on-blue --sets $SETS --released --episodes 200 --seed 5000
col rel_b_eps --teacher scripted --stacked green-on-magenta --task red-on-blue --condition four-objects --sets $SETS --released --episodes 150 --seed 6000
col one_a_eps --teacher scripted --task red-on-blue --sets $S15 --episodes 150 --seed 8000
col one_b_eps --teacher scripted --task red-on-blue --condition four-objects --sets $S15 --episodes 100 --seed 9000
for d in rel_a rel_b one_a one_b; do ren ${d}_eps ${d}_views; done
D4=("${C[@]}" rel_a_views rel_b_views one_a_views one_b_views)
bc student_r4 --dataset "${D4[@]}" --init-from student_sx2/last --steps 1500

stage "round 5: the expert finishes programs from the round-4 student's own handovers"
MIX=cubes,set1,cubes,set2,cubes,set3,cubes,set4,cubes,set5
ho() { [ -e "$1" ] || $DD handovers --policy checkpoint:student_r4/last --sets $MIX --at 0,15,30 --out "$@"; }
ho ho_triple.npz --program triple-stack --episodes 100 --seed 200000
ho ho_towers.npz --program two-towers --episodes 60 --seed 210000
for n in triple towers; do  # keep 80% of the starts: the expert finishes ~90% of them
  k=$(( $("$ROOT/.venv/bin/python" -c "import numpy; print(len(numpy.load('ho_$n.npz')['seed']))") * 8 / 10 ))
  col ${n}_eps --teacher scripted --starts ho_$n.npz --episodes $k
  ren ${n}_eps ${n}_views
done
E5=("${D4[@]}" triple_views towers_views)
bc student_r5 --dataset "${E5[@]}" --init-from student_r4/last --steps 1500
stage "round 5b: weighted toward what follows a switch (handovers and released starts)"
H5=(triple_views towers_views rel_a_views rel_b_views one_a_views)
bc student_r5b --dataset "${H5[@]}" --init-from student_r5/last --steps 1500
stage "round 5c: every kind of episode, each a share of the batches (handovers 60%)"
bc student_r5c --dataset triple_views towers_views rel_a_views rel_b_views one_a_views one_b_views \
  "$DEMO/teacher_views" tower_views --dataset-weights 0.35 0.25 0.1 0.1 0.05 0.05 0.05 0.05 \
  --init-from student_r5/last --steps 1500
stage "done: $WORK/student_r5c/last"
