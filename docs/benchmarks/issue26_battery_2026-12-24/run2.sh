#!/bin/bash
set -u
B=BEFORE_WORKTREE; A=AFTER_WORKTREE; O=OUT
PY=python
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
run() { local label=$1 dir=$2 out=$3; shift 3
  echo "$(date -u +%T) start $label $out load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log
  (cd $dir && PYTHONPATH=$dir $PY -m precise_insert.cli bench "$@" --json > $O/$out.json 2> $O/$out.err)
  echo "$(date -u +%T) end   $label $out rc $? load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log; }
run after $A vec_after_1 env --variants blend --steps 400 --vector-steps 400 --vector-envs 2 4
run before $B vec_before_1 env --variants blend --steps 400 --vector-steps 400 --vector-envs 2 4
run after $A vec_after_2 env --variants blend --steps 400 --vector-steps 400 --vector-envs 2 4
echo done2 >> $O/log
