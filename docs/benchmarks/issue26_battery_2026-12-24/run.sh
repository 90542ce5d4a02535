#!/bin/bash
# Issue 26 idle-machine battery: before (59520d7, the filing) / after (HEAD) alternating.
set -u
B=BEFORE_WORKTREE; A=AFTER_WORKTREE; O=OUT
PY=python
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
run() { # label dir outfile args...
  local label=$1 dir=$2 out=$3; shift 3
  echo "$(date -u +%T) start $label $out load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log
  (cd $dir && PYTHONPATH=$dir $PY -m precise_insert.cli bench "$@" --json > $O/$out.json 2> $O/$out.err)
  echo "$(date -u +%T) end   $label $out rc $? load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log
}
for r in 1 2; do
  run before $B learners_before_$r learners
  run after  $A learners_after_$r learners
done
for r in 1 2; do
  run before $B env_before_$r env
  run after  $A env_after_$r env --train-tier
done
run after $A sim_after sim --peer mujoco --scenarios round_peg_20um,frame_insert,peg_skill
run before $B sim_before sim --peer mujoco --scenarios round_peg_20um,frame_insert,peg_skill
echo done >> $O/log
