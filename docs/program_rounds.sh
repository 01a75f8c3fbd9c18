#!/bin/bash
# The program-aware executor of the README's "Dispatcher programs" (issue 21), from a finished
# `make demo`: switch-point episodes of the teacher and of the scripted expert, rendered
# through the dispatcher, and behaviour cloning in rounds from the demo student's weights, each
# round on the demo's views and every earlier round's episodes (`train --dataset A B ...`: as
# on their merge, bit for bit, without writing it). Every finished stage is skipped on a re-run.
#
#   bash docs/program_rounds.sh [WORKDIR]      # from the repository root; WORKDIR: runs/programs
#   python bench/programs.py --policy checkpoint:WORKDIR/student_r8/last --episodes 50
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
ho() { [ -e "$3" ] || $DD handovers --policy checkpoint:$1 --sets $2 --out "${@:3}"; }
finish() {  # the expert from every start of ho_$1.npz; keep 80%: it finishes ~90% of them
  local k=$(( $("$ROOT/.venv/bin/python" -c "import numpy; print(len(numpy.load('ho_$1.npz')['seed']))") * 8 / 10 ))
  col $1_eps --teacher scripted --starts ho_$1.npz --episodes $k
  ren $1_eps $1_views
}
ho student_r4/last $MIX ho_triple.npz --at 0,15,30 --program triple-stack --episodes 100 --seed 200000
ho student_r4/last $MIX ho_towers.npz --at 0,15,30 --program two-towers --episodes 60 --seed 210000
finish triple
finish towers
E5=("${D4[@]}" triple_views towers_views)
bc student_r5 --dataset "${E5[@]}" --init-from student_r4/last --steps 1500
stage "round 5b: weighted toward what follows a switch (handovers and released starts)"
H5=(triple_views towers_views rel_a_views rel_b_views one_a_views)
bc student_r5b --dataset "${H5[@]}" --init-from student_r5/last --steps 1500
stage "round 5c: every kind of episode, each a share of the batches (handovers 60%)"
bc student_r5c --dataset triple_views towers_views rel_a_views rel_b_views one_a_views one_b_views \
  "$DEMO/teacher_views" tower_views --dataset-weights 0.35 0.25 0.1 0.1 0.05 0.05 0.05 0.05 \
  --init-from student_r5/last --steps 1500
stage "round 6: the expert relabels round 5c's first steps after a switch; first 20 frames x10"
ho student_r5c/last $MIX ho_triple6.npz --at 0,4,8,12,16,20 --program triple-stack --episodes 60 --seed 220000
ho student_r5c/last $MIX ho_towers6.npz --at 0,4,8,12,16,20 --program two-towers --episodes 40 --seed 230000
finish triple6
finish towers6
bc student_r6 --dataset triple6_views towers6_views triple_views towers_views rel_a_views \
  rel_b_views one_a_views one_b_views "$DEMO/teacher_views" tower_views \
  --dataset-weights 0.2 0.2 0.1 0.15 0.07 0.07 0.06 0.05 0.05 0.05 \
  --start-weight 10 --start-frames 20 --init-from student_r5c/last --steps 3000
stage "rounds 7-8: DAgger on the first call: the expert finishes the student's own calls on sets 1-5"
OWN=set1,set2,set3,set4,set5,set1,set2,set3  # sets 1-3 twice as often
own() { ho "$1" $OWN "$2" --calls 1,2 --at 0,15,30,45,60,90,120 "${@:3}"; }
own student_r6/last ho_triple7.npz --program triple-stack --episodes 64 --seed 240000
own student_r6/last ho_towers7.npz --program two-towers --episodes 48 --seed 250000
finish triple7
finish towers7
bc student_r7 --dataset triple7_views towers7_views triple6_views towers6_views triple_views \
  towers_views rel_a_views rel_b_views one_a_views one_b_views "$DEMO/teacher_views" tower_views \
  --dataset-weights 0.15 0.15 0.15 0.15 0.07 0.1 0.05 0.05 0.04 0.03 0.03 0.03 \
  --start-weight 10 --start-frames 20 --init-from student_r6/last --steps 3000
own student_r7/last ho_triple8.npz --program triple-stack --episodes 64 --seed 260000
own student_r7/last ho_towers8.npz --program two-towers --episodes 48 --seed 270000
finish triple8
finish towers8
bc student_r8 --dataset triple8_views towers8_views triple7_views towers7_views triple6_views \
  towers6_views triple_views towers_views rel_a_views rel_b_views one_a_views one_b_views \
  "$DEMO/teacher_views" tower_views \
  --dataset-weights 0.12 0.12 0.12 0.12 0.12 0.12 0.05 0.07 0.04 0.04 0.03 0.02 0.02 0.01 \
  --start-weight 10 --start-frames 20 --init-from student_r7/last --steps 3000
stage "done: $WORK/student_r8/last"
