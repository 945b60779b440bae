#!/usr/bin/env bash
# The workflow on a real (one-node) SLURM cluster gives the same results as a local run.
#
#   bash tests/slurm/run_slurm_test.sh
#
# Starts the test cluster (tests/slurm/cluster.sh; installs slurm-wlm and munge as root if
# missing), makes two copies of this working tree, writes the demo cohort once, runs the whole
# workflow (whatever `rule all` asks for) with the local profile in one copy and with the slurm
# profile (`--executor slurm`, status by squeue since accounting is off) in the other, and
# compares every output file (tests/slurm/compare_outputs.py). Exits non-zero with a message on
# any failure or difference; the daemons are stopped on exit whatever happens.
#
# Environment: WAISTMODEL_SLURM_KEEP=1 keeps the work folder; WAISTMODEL_SLURM_TIMEOUT_S bounds
# each workflow run (default 3600 s).
set -euo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
PLUGIN_PIN="snakemake-executor-plugin-slurm==2.8.0"
TIMEOUT_S=${WAISTMODEL_SLURM_TIMEOUT_S:-3600}
PY="$REPO/.venv/bin/python"
SNAKEMAKE="$REPO/.venv/bin/snakemake"

say() { echo "slurm test: $*"; }
fail() {
  echo "slurm test: FAILED: $*" >&2
  exit 1
}

[ "$(id -u)" = 0 ] || command -v slurmctld >/dev/null 2>&1 ||
  fail "run as root (it installs and starts SLURM), or install slurm-wlm and munge first"

# --- the Python environment (the Makefile's), plus the executor plugin ---
if [ ! -x "$SNAKEMAKE" ]; then
  say "creating the virtual environment (make .venv/.installed-stamp)"
  make -C "$REPO" --no-print-directory .venv/.installed-stamp
fi
if ! "$PY" -c "import snakemake_executor_plugin_slurm" 2>/dev/null; then
  say "installing $PLUGIN_PIN"
  "$PY" -m pip install --quiet "$PLUGIN_PIN"
fi

WORK=$(mktemp -d /tmp/waistmodel-slurm-test.XXXXXX)
export WAISTMODEL_SLURM_STATE="$WORK/cluster"
export SLURM_CONF="$WAISTMODEL_SLURM_STATE/slurm.conf"
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  bash "$REPO/tests/slurm/cluster.sh" stop || true
  if [ "${WAISTMODEL_SLURM_KEEP:-0}" = 1 ] || [ "$rc" != 0 ]; then
    echo "slurm test: work folder kept: $WORK (logs: $WORK/*.log)" >&2
  else
    rm -rf "$WORK"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

bash "$REPO/tests/slurm/cluster.sh" start

# --- two copies of the working tree (uncommitted files included; no venv, results, demo data) ---
copy_tree() {
  mkdir -p "$2"
  tar -C "$1" --exclude=./.git --exclude=./.venv --exclude=./results --exclude=./.snakemake \
    --exclude=./raw/demo --exclude=./benchmarks/out -cf - . | tar -C "$2" -xf -
}
LOCAL="$WORK/local"
CLUSTER="$WORK/cluster-run"
copy_tree "$REPO" "$LOCAL"
(cd "$LOCAL" && PYTHONPATH="$LOCAL/workflow/src" "$PY" -m waistmodel demo-cohort --out raw/demo)
copy_tree "$LOCAL" "$CLUSTER"
cp -a "$LOCAL/raw/demo" "$CLUSTER/raw/demo"
# one cluster job per model unit (a subject's trials of one session), as the profile groups them
n_subjects=$(cd "$LOCAL" && PYTHONPATH="$LOCAL/workflow/src" "$PY" -c "from waistmodel.cohort import load_cohort; print(len(load_cohort('config/subjects.tsv', check_files=False)))")

run_workflow() { # name, folder, snakemake options...
  local name=$1 dir=$2 start
  shift 2
  say "$name run in $dir"
  start=$(date +%s)
  if ! (cd "$dir" && PYTHONPATH="$dir/workflow/src" timeout "$TIMEOUT_S" "$SNAKEMAKE" "$@") \
    >"$WORK/$name.log" 2>&1; then
    tail -n 40 "$WORK/$name.log" >&2
    fail "the $name run failed; full log: $WORK/$name.log"
  fi
  say "$name run done in $(($(date +%s) - start)) s"
}

run_workflow local "$LOCAL" --profile workflow/profiles/local
run_workflow slurm "$CLUSTER" --profile workflow/profiles/slurm \
  --slurm-status-command squeue --slurm-init-seconds-before-status-checks 2

# --- it really ran on the cluster: one completed SLURM job per subject at least ---
completed=$(squeue --noheader --states=all --format=%T | grep -c '^COMPLETED$' || true)
failed=$(squeue --noheader --states=all --format=%T | grep -vc '^COMPLETED$' || true)
say "SLURM jobs: $completed completed, $failed not completed ($n_subjects model units)"
[ "$failed" = 0 ] || fail "$failed SLURM job(s) did not complete; see $WORK/slurm.log"
[ "$completed" -ge "$n_subjects" ] ||
  fail "only $completed SLURM jobs for $n_subjects model units: did the run use the cluster?"

# --- same outputs ---
"$PY" "$REPO/tests/slurm/compare_outputs.py" "$LOCAL/results" "$CLUSTER/results" ||
  fail "the local and the SLURM run differ (list above)"
say "passed"
