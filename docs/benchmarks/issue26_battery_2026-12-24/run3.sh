#!/bin/bash
set -u
B=BEFORE_WORKTREE; A=AFTER_WORKTREE; O=OUT
PY=python
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
run() { local label=$1 dir=$2 out=$3; shift 3
  echo "$(date -u +%T) start $label $out load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log
  (cd $dir && PYTHONPATH=$dir $PY -m precise_insert.cli bench "$@" --json > $O/$out.json 2> $O/$out.err)
  echo "$(date -u +%T) end   $label $out rc $? load $(cut -d' ' -f1-3 /proc/loadavg)" >> $O/log; }
for r in 1 2; do
run before $B long_before_$r env --variants hybrid gmr --steps 240 --vector-steps 1 --vector-envs 2
run after $A long_after_$r env --variants hybrid gmr --steps 240 --vector-steps 1 --vector-envs 2
done
echo done3 >> $O/log
