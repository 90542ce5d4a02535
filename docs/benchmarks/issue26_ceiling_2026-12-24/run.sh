#!/bin/bash
# idle-window battery of the ninth session: bench learners before (d6f845c) / after (main), bench env --profile
set -u
D=/work/runs38/battery
PY=/work/main/.venv/bin/python
cd /work/runs38/code_d6f845c && OMP_NUM_THREADS=1 PYTHONPATH=$PWD $PY -m precise_insert.cli bench learners --json > $D/learners_before_1.json 2>$D/err_b1.txt
cd /work/main && OMP_NUM_THREADS=1 $PY -m precise_insert.cli bench learners --json > $D/learners_after_1.json 2>$D/err_a1.txt
cd /work/runs38/code_d6f845c && OMP_NUM_THREADS=1 PYTHONPATH=$PWD $PY -m precise_insert.cli bench learners --json > $D/learners_before_2.json 2>$D/err_b2.txt
cd /work/main && OMP_NUM_THREADS=1 $PY -m precise_insert.cli bench learners --json > $D/learners_after_2.json 2>$D/err_a2.txt
cd /work/main && OMP_NUM_THREADS=1 $PY -m precise_insert.cli bench env --profile --train-tier --steps 120 --vector-envs 2 --vector-steps 10 --json > $D/env_profile.json 2>$D/err_env.txt
echo done > $D/finished
