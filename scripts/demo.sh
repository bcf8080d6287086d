#!/usr/bin/env bash
# The main job on the sample logs (README, first command).
set -euo pipefail
OUT=${1:-demo_out}
IMPACT=.venv/bin/impact
mkdir -p "$OUT"
echo "== sample logs: what they hold"
for f in sample_logs/*.mcap sample_logs/*.bag sample_logs/*.csv sample_logs/*/metadata.yaml; do
  [ -e "$f" ] || continue
  $IMPACT simulate info "$f"
done
