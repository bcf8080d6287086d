#!/usr/bin/env bash
# All benchmarks (README: `make bench`). Each prints its own ratios, measured side by side in one run.
set -uo pipefail
PY=.venv/bin/python
status=0
for b in bench/plan.py bench/tables_lookup.py bench/lookup_one.py bench/tables_build.py bench/tables_paths.py bench/identify.py; do
  if [ -f "$b" ]; then
    echo "================ $b"
    $PY "$b" "$@" || status=1
  fi
done
exit $status
