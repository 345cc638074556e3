#!/usr/bin/env bash
# The baffle study (cases/paper) and the viewer's cost, in one device call on a GPU machine.
#
# There (after the Warp staging calls of ../shared/device/README.md), carry
#   [".devwarp/c", ".devdeps", ".devviewer/site"] and run
#   source .devwarp/c/install.sh && export PYTHONPATH=$PWD/.devdeps:$PYTHONPATH && bash benchmarks/gpu_study_session.sh
# Back under $OUT (at most 8 files): gpu.txt, study_log.txt, study.tgz (the runs' probes, summaries
# and the snapshot at t = 6.08 T, and the report), viewer_log.txt, viewer_cost_cuda.json.
# Here: tar xzf study.tgz -C runs/ && warpsph study cases/paper --report-only --runs runs/study_runs
set -u
O=${OUT:-/tmp/out}; DX=${1:-0.01}; LIM=${2:-400}
mkdir -p "$O"
export PYTHONUNBUFFERED=1 PYTHONPATH=$PWD:${PYTHONPATH:-}
nvidia-smi --query-gpu=name,driver_version --format=csv > "$O/gpu.txt" 2>&1
# one case at a time on the one GPU (JOBS=7: all at once, measured slower); snapshots only at 0, 6.08 T,
# 12.16 T, 18.24 T (Fig. 5)
timeout "$LIM" python3 -m warpsph_studies study cases/paper --device cuda --jobs "${JOBS:-1}" --spacing "$DX" \
  --runs /tmp/study_runs --out /tmp/study_runs/report \
  --set output.snapshot_interval=8.53632 --set output.walls=false > "$O/study_log.txt" 2>&1
echo "study rc=$?" >> "$O/study_log.txt"
for p in $(pgrep -f "m warpsph run .*cases/paper/"); do kill "$p"; done  # runs a cut study left (never the caller)
tar czf "$O/study.tgz" -C /tmp study_runs
PYTHONPATH=$PWD/.devviewer/site:$PYTHONPATH timeout 150 python3 -m benchmarks.viewer_cost --device cuda \
  --client websocket --steps 400 --repeat 3 --out "$O/viewer_cost_cuda.json" > "$O/viewer_log.txt" 2>&1
echo "viewer rc=$?" >> "$O/viewer_log.txt"
