#!/usr/bin/env bash
# The Kitchen reproduction and the skill baselines at cpu scale, in order and resumable on any machine:
#
#   bash scripts/kitchen_sweeps.sh [STORAGE] [SWEEP ...]      (default: sweeps, every sweep below)
#   bash scripts/kitchen_sweeps.sh --archive [STORAGE]        (archive and report what has finished)
#
# Each sweep continues from STORAGE/<name>-cpu, or else from its committed archive (copied there
# first), takes the trials it shares with the sweeps before it (`--reuse`: the same train config is
# never trained twice) and is archived and reported into docs/results after it ends. Trials run two at a
# time, one CPU each. A sweep killed part-way (a session that ends) goes on where it stopped when this
# is run again; `--archive` saves its finished trials first. RAPS (default: raps) and RESULTS (default:
# docs/results) may be set in the environment.
set -euo pipefail
cd "$(dirname "$0")/.."
RAPS=${RAPS:-raps}
RESULTS=${RESULTS:-docs/results}
export MUJOCO_GL=${MUJOCO_GL:-egl}

ARCHIVE_ONLY=0
if [ "${1:-}" = "--archive" ]; then ARCHIVE_ONLY=1; shift; fi
STORAGE=${1:-sweeps}
shift || true
ORDER=(kitchen-pilot skill-baselines kitchen-single kitchen-joint-velocity kitchen-multitask
       ablation-no-dummy ablation-6dof-dummy)
if [ $# -gt 0 ]; then SWEEPS=("$@"); else SWEEPS=("${ORDER[@]}"); fi

results_dir() {  # where a sweep's report and archive are committed
  case $1 in
    skill-baselines|metaworld-six) echo "$RESULTS/$1" ;;
    *) echo "$RESULTS/kitchen/$1" ;;
  esac
}

reuses() {  # the sweeps whose finished trials a sweep takes
  case $1 in
    skill-baselines) echo "kitchen-pilot metaworld-six kitchen-single" ;;
    kitchen-single) echo "kitchen-pilot skill-baselines" ;;
    ablation-no-dummy|ablation-6dof-dummy) echo "kitchen-single" ;;
    *) echo "" ;;
  esac
}

source_of() {  # a sweep's live directory if it has one, else its archive, else nothing
  if [ -f "$STORAGE/$1-cpu/sweep.json" ]; then echo "$STORAGE/$1-cpu"
  elif [ -f "$(results_dir "$1")/sweep/sweep.json" ]; then echo "$(results_dir "$1")/sweep"
  fi
}

archive() {
  local name=$1 dir="$STORAGE/$1-cpu"
  [ -f "$dir/sweep.json" ] || return 0
  nice -n 19 "$RAPS" report "$dir" --out "$(results_dir "$name")" --archive
}

kitchen_report() {  # the Kitchen sweeps' combined report, from their archives, once there are two
  local archives=("$RESULTS"/kitchen/*/sweep)
  [ ${#archives[@]} -ge 2 ] && [ -e "${archives[1]}" ] || return 0
  nice -n 19 "$RAPS" report "${archives[@]}" --out "$RESULTS/kitchen"
}

for name in "${SWEEPS[@]}"; do
  [ -f "experiments/$name.yaml" ] || { echo "kitchen_sweeps: no experiments/$name.yaml (allowed: ${ORDER[*]})" >&2; exit 2; }
done

if [ $ARCHIVE_ONLY = 1 ]; then
  for name in "${SWEEPS[@]}"; do archive "$name"; done
  kitchen_report
  exit 0
fi

mkdir -p "$STORAGE"
for name in "${SWEEPS[@]}"; do
  dir="$STORAGE/$name-cpu" archived="$(results_dir "$name")/sweep"
  if [ ! -e "$dir" ] && [ -f "$archived/sweep.json" ]; then cp -r "$archived" "$dir"; fi
  # A sweep that exists goes on with the experiment file it started with (its copy in the sweep
  # directory): `--resume` refuses a changed file, and experiments/ may have moved on (a new protocol).
  exp="experiments/$name.yaml"
  [ -f "$dir/sweep.json" ] && [ -f "$dir/experiment.yaml" ] && exp="$dir/experiment.yaml"
  args=(sweep "$exp" --scale cpu --storage "$STORAGE" --max-concurrent 2)
  [ -f "$dir/sweep.json" ] && args+=(--resume)
  sources=()
  for other in $(reuses "$name"); do
    src=$(source_of "$other")
    [ -n "$src" ] && sources+=("$src")
  done
  [ ${#sources[@]} -gt 0 ] && args+=(--reuse "${sources[@]}")
  echo "== $(date -u +%FT%TZ) $RAPS ${args[*]}"
  status=0
  "$RAPS" "${args[@]}" || status=$?
  echo "== $(date -u +%FT%TZ) $name ended with $status"
  archive "$name"
done
kitchen_report
