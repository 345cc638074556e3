#!/usr/bin/env bash
# The GPU measurements of benchmarks/results/NOTES-perf.md, each process time-boxed.
#
# Here, in the project root:  bash benchmarks/gpu_session.sh prepare [BEFORE_COMMIT] [CAPTURE_COMMIT]
#   makes .devnew/ (HEAD's warpsph, cases, benchmarks), .devbase/ (BEFORE_COMMIT, default 2990824:
#   row-major lists, one atomic a row, a 128 x 128 hash grid) and .devcap/ (CAPTURE_COMMIT, default
#   6d73d9d: the step with host reads), all excluded from git; each gets HEAD's benchmarks, so all
#   are timed by the same script. Needs .devwarp/ (a Warp wheel for the host, staged in three parts: the host takes at most 64 MiB a call) and .devdeps/: the
#   dependencies the GPU host lacks, unpacked from their wheels for its Python (3.12): msgspec, tomli-w,
#   distributed and what it needs (`pip download --python-version 3.12 --only-binary=:all: --platform
#   manylinux2014_x86_64 msgspec tomli-w distributed -d W`, then unzip each wheel into .devdeps; 23 MB).
# There: the staging calls of .devwarp (keep.sh of a, keep.sh of b), then with carry
#   [".devwarp/c", ".devdeps", ".devnew", ".devbase", ".devcap", ".devviewer/site"]
#   source .devwarp/c/install.sh && export PYTHONPATH=$PWD/.devdeps:$PYTHONPATH && bash .devnew/benchmarks/gpu_session.sh run
#   (about 9 minutes: the step benchmarks) and, on the warm machine, the same with `... gpu_session.sh more`
#   (the 5 mm sloshing run against real time, the viewer's cost at 108,000 fluid particles, the
#   dam break). The records (at most 8 files a call) come back under $OUT.
# `all` (about 9 minutes): the step at 10k..4M, the 5 mm run, the 10^4 probes for the CPU comparison, the viewer.
# `last` (about 5 minutes): the 1M step and the 5 mm run alone.
# `first` (about 7 minutes): the headline figures alone (HEAD at 10k, 100k, 1M and 4M, the 5 mm run
# against real time, the dam break), for a lease with little device time left.
# `study` (about 4 minutes): the seven-case baffle study at 10 mm (STUDY_DX: one or more spacings), 20 periods,
# one case at a time (study_log.txt, study.tgz: the runs' summaries and probes, study_records.jsonl); each run
# checkpoints every period, so a call cut by STUDY_S is taken up by the next call on the warm machine.
# `check` (about 1 minute): benchmarks/cuda_check.py against benchmarks/results/cuda_check_cpu_reference.json
# (rewrite it here with `python -m benchmarks.cuda_check --write-reference FILE` when the kernels change).
# `random` (RANDOM_S, default 500 s): RANDOM_COUNT random cases of tests/random_cases.py, the defaults untouched
# (benchmarks/random_batch.py), one record line each in random_batch.jsonl.
# `cases` (CASES_S, default 450 s): CASES_LIST random cases of seed CASES_SEED side by side, CASES_SET laid over each.
# `front` (FRONT_S, default 300 s): the dam-break front at a/40, a/80, a/160 and cfl 0.4, 0.2, 0.1.
# `slosh` (SLOSH_S, default 500 s): the runs SLOSH_RUNS names ("name|--set k=v ...;name2|..."), SLOSH_JOBS at a time, resumable.
# `4m` (about 3 minutes): the 4M step with a smooth start, and with the impulsive start and ten wall
# rounds (docs/walls.md: three rounds let the walls run ahead of the fluid at 0.33 mm).
# A dry run on the CPU at small sizes: bash benchmarks/gpu_session.sh run cpu /tmp/dry small
set -u
mode=${1:-run}
if [ "$mode" = prepare ]; then
  before=${2:-2990824}; capture=${3:-6d73d9d}
  rm -rf .devbase .devnew .devcap && mkdir .devbase .devnew .devcap
  git archive "$before" warpsph cases | tar -x -C .devbase
  git archive "$capture" warpsph cases | tar -x -C .devcap
  git archive HEAD warpsph warpsph_studies cases benchmarks viewer data tests/random_cases.py | tar -x -C .devnew
  rm -rf .devnew/benchmarks/results && cp -r .devnew/benchmarks .devbase/ && cp -r .devnew/benchmarks .devcap/
  git rev-parse --short "$before" > .devbase/COMMIT && git rev-parse --short "$capture" > .devcap/COMMIT
  git rev-parse --short HEAD > .devnew/COMMIT
  for d in /.devbase/ /.devnew/ /.devcap/; do grep -qx "$d" .git/info/exclude || echo "$d" >> .git/info/exclude; done
  echo "prepared .devbase ($before), .devcap ($capture) and .devnew ($(git rev-parse --short HEAD))"
  exit 0
fi
DEV=${2:-cuda}; O=${3:-${OUT:-/tmp/out}}; SIZE=${4:-full}
mkdir -p "$O"
export PYTHONUNBUFFERED=1
R=$(pwd)
LOG=$O/log.txt
if [ "$SIZE" = small ]; then S3="1000 2000"; S4=3000; S2="1000"; S5=2000; S6="1000 2000"
else S3="10000 100000 1000000"; S4=4000000; S2="10000 100000"; S5=1000000; S6="100000 1000000"; fi
(nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.mem,temperature.gpu,power.draw --format=csv 2>&1 || true) > "$O/gpu.txt"
b() { local name=$1 dir=$2 lim=$3; shift 3; echo "=== $name $(date +%T)" >> "$LOG"
  (cd "$R/$dir" && timeout "$lim" python3 -m benchmarks.step --device "$DEV" --out "$O/$name.json" "$@") >> "$LOG" 2>&1
  echo "=== $name rc=$? $(date +%T)" >> "$LOG"; }
run5mm() {  # the paper's tank at 5 mm (17,280 fluid particles) for 5 s against real time: an ordinary run
  (cd "$R/.devnew" && timeout "$1" python3 -m warpsph run cases/sloshing.toml --device "$DEV" --quiet \
     --set particles.spacing=0.005 --set time.end=5.0 --set output.snapshots=false --out /tmp/run5mm) > "$O/run5mm_log.txt" 2>&1
  echo "rc=$?" >> "$O/run5mm_log.txt"; cp /tmp/run5mm/summary.json "$O/run5mm_summary.json" 2>/dev/null; }
viewer() {  # the viewer's cost at 108,000 fluid particles with a websocket client
  (cd "$R/.devnew" && PYTHONPATH=$PWD:$R/.devviewer/site:${PYTHONPATH:-} timeout "$1" python3 -m benchmarks.viewer_cost \
     --device "$DEV" --client websocket --steps 4000 --repeat 3 --work /tmp/vc --out "$O/viewer_cost_cuda.json") > "$O/viewer_log.txt" 2>&1
  echo "rc=$?" >> "$O/viewer_log.txt"; }
if [ "$mode" = run ]; then
  b step_sloshing_after .devnew 170 --sizes $S3 --check-graph --label "after: slot-major lists, block sums, grid sized to the tank"
  b step_sloshing_before .devbase 90 --sizes $S3 --no-baseline --label "before: row-major lists, an atomic a row, 128 x 128 grid"
  b step_sloshing_rowmajor .devnew 45 --sizes $S5 --no-baseline --set particles.neighbor_layout=particle \
    --label "after but row-major lists (attribution)"
  b step_sloshing_jacobi_pc .devnew 60 --sizes $S2 $S5 --no-baseline --set solver.preconditioner=jacobi \
    --label "after but CG with the diagonal preconditioner (attribution)"
  b step_sloshing_4M .devnew 60 --sizes $S4 --steps 5 --warmup 2 --stage-steps 1 --no-baseline --label "after, 4M"
  b step_dam_break .devnew 45 --case dam_break --sizes $S6 --no-baseline --label "after"
elif [ "$mode" = last ]; then
  # the two headline figures in about 5 minutes: HEAD at 10k, 100k, 1M; the 5 mm run against real time
  b step_sloshing_after .devnew 170 --sizes $S3 --check-graph --label "after: slot-major lists, block sums, grid sized to the tank"
  run5mm 110
elif [ "$mode" = first ]; then
  # the headline figures in one call of about 7 minutes, for a lease with little device time left
  b step_sloshing_after .devnew 170 --sizes $S3 --check-graph --label "after: slot-major lists, block sums, grid sized to the tank"
  b step_sloshing_4M .devnew 60 --sizes $S4 --steps 5 --warmup 2 --stage-steps 1 --no-baseline --label "after, 4M"
  run5mm 110
  b step_dam_break .devnew 45 --case dam_break --sizes $S6 --no-baseline --label "after"
elif [ "$mode" = all ]; then
  # everything of one lease's second call (about 9 minutes): the step at 10k..1M and 4M, the 5 mm run
  # against real time, the probes at 10^4 for the CPU comparison here, the viewer's cost
  b step_sloshing_after .devnew 170 --sizes $S3 --check-graph --label "after: slot-major lists, block sums, grid sized to the tank"
  b step_sloshing_4M .devnew 60 --sizes $S4 --steps 5 --warmup 2 --stage-steps 1 --no-baseline --label "after, 4M"
  run5mm 110
  (cd "$R/.devnew" && timeout 70 python3 -m benchmarks.device_compare cases/sloshing.toml --devices "$DEV" --end 2.0 \
     --set particles.spacing=0.0066 --out "$O/sloshing_10k_cuda.json") > "$O/compare_log.txt" 2>&1
  echo "rc=$?" >> "$O/compare_log.txt"
  viewer 130
elif [ "$mode" = study ]; then
  start=$(date +%s)
  # STUDY_CASES (cases/paper), STUDY_DX (default 0.01), STUDY_JOBS (1), STUDY_SET (more --set options, e.g. "--set motion.ramp=0")
  (cd "$R/.devnew" && timeout "${STUDY_S:-300}" python3 -m warpsph_studies study "${STUDY_CASES:-cases/paper}" --device "$DEV" \
     --jobs "${STUDY_JOBS:-1}" --spacing ${STUDY_DX:-0.01} --checkpoint-interval 1.404 --runs /tmp/study_runs --out /tmp/study_runs/report \
     --set output.snapshot_interval=8.53632 --set output.walls=false ${STUDY_SET:-}) > "$O/study_log.txt" 2>&1
  echo "study dx=${STUDY_DX:-0.01} jobs=${STUDY_JOBS:-1} set=${STUDY_SET:-} rc=$? wall $(( $(date +%s) - start )) s" >> "$O/study_log.txt"
  for p in $(pgrep -f "m warpsph run .*(cases/paper/|--resume /tmp/study_runs)"); do kill "$p"; done  # a cut study's runs
  sleep 1; tar czf "$O/study.tgz" --exclude=snapshots --exclude=checkpoint.npz -C /tmp study_runs
elif [ "$mode" = random ]; then
  # RANDOM_COUNT random cases (benchmarks/random_batch.py; RANDOM_SET e.g. "--particles 8000 30000 --periods 5")
  (cd "$R/.devnew" && timeout "${RANDOM_S:-500}" python3 -m benchmarks.random_batch --device "$DEV" --count "${RANDOM_COUNT:-50}" \
     --jobs "${RANDOM_JOBS:-1}" --out "$O/random_batch.jsonl" ${RANDOM_SET:-}) > "$O/random_log.txt" 2>&1
  echo "rc=$?" >> "$O/random_log.txt"
elif [ "$mode" = cases ]; then
  # chosen random cases side by side (CASES_LIST, default "8 9 17 20" of CASES_SEED 11; CASES_SET e.g.
  # "--set solver.correction_floor=0.6"; CASES_S, default 450 s), one record file each: cases_<i>.jsonl
  for i in ${CASES_LIST:-8 9 17 20}; do
    (cd "$R/.devnew" && timeout "${CASES_S:-450}" python3 -m benchmarks.random_batch --device "$DEV" --seed "${CASES_SEED:-11}" \
       --first "$i" --count 1 --particles 8000 40000 --periods 5 --timeout "$(( ${CASES_S:-450} - 10 ))" \
       --out "$O/cases_$i.jsonl" ${CASES_SET:-}) > "$O/cases_${i}_log.txt" 2>&1 &
  done
  wait
elif [ "$mode" = front ]; then
  # the dam-break front against dt and dx (benchmarks/front_convergence.py): a/40, a/80, a/160 at cfl 0.4, 0.2, 0.1
  (cd "$R/.devnew" && timeout "${FRONT_S:-300}" python3 -m benchmarks.front_convergence --device "$DEV" \
     --spacings ${FRONT_DX:-0.00365 0.001825 0.0009125} --cfls 0.4 0.2 0.1 --min-neighbors 0 2 3 \
     --out "$O/front_convergence.json") > "$O/front_log.txt" 2>&1
  echo "rc=$?" >> "$O/front_log.txt"
elif [ "$mode" = 4m ]; then
  b step_sloshing_4M_ramp .devnew 70 --sizes $S4 --steps 10 --warmup 2 --stage-steps 1 --no-baseline \
    --set motion.ramp=1.404 --label "4M, smooth start"
  b step_sloshing_4M_walls10 .devnew 100 --sizes $S4 --steps 10 --warmup 2 --stage-steps 1 --no-baseline \
    --set solver.wall_iterations=10 --label "4M, impulsive start, ten wall rounds"
elif [ "$mode" = check ]; then
  # the kernels on CUDA against the CPU's figures recorded here (the staged Warp cannot build CPU kernels there)
  (cd "$R/.devnew" && timeout "${CHECK_S:-150}" python3 -m benchmarks.cuda_check --out "$O/cuda_check.json" \
     --reference "$R/benchmarks/results/cuda_check_cpu_reference.json") > "$O/cuda_check_log.txt" 2>&1
  echo "rc=$?" >> "$O/cuda_check_log.txt"
elif [ "$mode" = slosh ]; then
  # SLOSH_RUNS: "name|--set a=b --set c=d;name2|..." runs of SLOSH_CASE (cases/sloshing.toml), each a
  # `warpsph run` with a checkpoint every period, SLOSH_JOBS (default 4) at a time: more share the card
  # so thinly that none finishes (the fifteenth lease: 19 at once, 16-23 steps a second each). Each
  # call resumes what the last one cut (runs in /tmp/slosh); SLOSH_S (default 500) seconds a call.
  W=/tmp/slosh; mkdir -p $W; L=${SLOSH_S:-500}
  IFS=';' read -ra specs <<< "${SLOSH_RUNS:-shipped|}"
  for spec in "${specs[@]}"; do
    name=${spec%%|*}; sets=${spec#*|}
    while [ "$(jobs -rp | wc -l)" -ge "${SLOSH_JOBS:-4}" ]; do sleep 5; done
    if [ -f $W/$name/checkpoint.npz ] && ! grep -q '"status": "\(completed\|unstable\)"' $W/$name/summary.json 2>/dev/null; then
      (cd "$R/.devnew" && timeout -s INT -k 40 $L python3 -m warpsph run --resume $W/$name --device "$DEV" --quiet \
         --checkpoint-interval 1.404 >> $W/$name.log 2>&1; echo "rc=$?" >> $W/$name.log) &
    elif [ ! -d $W/$name ]; then
      (cd "$R/.devnew" && timeout -s INT -k 40 $L python3 -m warpsph run "${SLOSH_CASE:-cases/sloshing.toml}" --device "$DEV" \
         --quiet --checkpoint-interval 1.404 --out $W/$name --set output.walls=false $sets > $W/$name.log 2>&1; echo "rc=$?" >> $W/$name.log) &
    fi
  done
  wait
  tar czf "$O/slosh.tgz" --exclude=snapshots --exclude='*.npz' -C /tmp slosh
elif [ "$mode" = more ]; then
  run5mm 100
  viewer 150
fi
