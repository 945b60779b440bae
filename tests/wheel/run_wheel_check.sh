#!/usr/bin/env bash
# The wheel works outside the repository: build it, install it into a fresh virtual environment
# and, in an empty folder far from the source tree, run the paper re-run, the demo generator and
# ingest -> model -> plan of one demo subject. Everything the package reads (schemas, the paper's
# tables) must come from inside the wheel.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
quiet() { "$@" 2> >(grep -v "^WARNING: Location" >&2); }  # this machine's pip mirrors' notes
echo "wheel check: building in $work"
quiet "$python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$repo"
"$python" -m venv "$work/venv"
quiet "$work/venv/bin/python" -m pip install --quiet --upgrade pip
quiet "$work/venv/bin/python" -m pip install --quiet "$work"/dist/waistmodel-*.whl
mkdir "$work/empty"
cd "$work/empty"
wm="$work/venv/bin/waistmodel"
"$wm" paper --out paper
"$wm" demo-cohort --out demo --subjects 2 >/dev/null
"$wm" ingest demo/S01.c3d --out S01 --subject S01
"$wm" model S01
"$wm" plan --model S01/model.json --out S01/plan >/dev/null
for f in paper/comparison.csv paper/report.html S01/pelvis.parquet S01/model.json S01/plan/plan.json; do
  test -s "$f" || { echo "wheel check: $f missing" >&2; exit 1; }
done
# nothing was read from the source tree
if "$work/venv/bin/python" -c "import waistmodel, sys; sys.exit('$repo' not in waistmodel.__file__)"; then
  echo "wheel check: the installed package resolves into the source tree" >&2
  exit 1
fi
echo "wheel check: passed (paper, demo-cohort, ingest, model, plan from the installed wheel)"
