#!/usr/bin/env bash
# The main job on the bundled sample logs (README, first command):
#   1. read every sample log back and say what it holds;
#   2. identify the material of each contact pair (stiffness, damping, 95 % intervals);
#   3. plan the maximum safe pre-impact velocity at one pose (paper eq. 15);
#   4. build a small robust table over poses x materials, verify it against the exact MPC;
#   5. run the paper's Fig. 4 experiment in closed-loop physics simulation, against the baseline;
#   6. a short safety campaign; then print a summary with the figures' paths.
# Re-running overwrites the previous outputs in OUT.
set -euo pipefail
OUT=${1:-demo_out}
IMPACT=${IMPACT:-.venv/bin/impact}
PY=${PY:-.venv/bin/python}
mkdir -p "$OUT/materials" "$OUT/figures"
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

step "1/6 sample logs: what they hold"
for f in sample_logs/foam_rosbag2_mcap sample_logs/foam.csv sample_logs/suction_rosbag2_sqlite3 \
         sample_logs/suction_franka_state.bag sample_logs/soft_soft.mcap sample_logs/soft_soft.parquet; do
  $IMPACT logs info "$f"
done

step "2/6 identify: stiffness and damping of each contact pair"
$IMPACT identify sample_logs/foam_rosbag2_mcap --name foam --max-penetration 0.04 \
  -o "$OUT/materials/foam.toml" --plot "$OUT/figures/identify_foam.png" --force
$IMPACT identify sample_logs/suction_franka_state.bag --name suction --max-penetration 0.015 \
  -o "$OUT/materials/suction.toml" --plot "$OUT/figures/identify_suction.png" --force
$IMPACT identify sample_logs/soft_soft.mcap --name soft_soft --max-penetration 0.05 \
  -o "$OUT/materials/soft_soft.toml" --plot "$OUT/figures/identify_soft_soft.png" --force

step "3/6 plan: maximum safe pre-impact velocity on the foam at (0.45, 0, 0.30) m"
$IMPACT plan --position 0.45,0,0.30 --material "$OUT/materials/foam.toml" --f-des 60 \
  --plot "$OUT/figures/plan_foam.png" --force

step "4/6 tables: a robust table over the approach corridor to (0.36, 0, 0.06) m, then verify it"
cat > "$OUT/grid.toml" <<TOML
# Demo grid: tool positions (m, base frame) along the approach corridor x the identified materials.
# 0.04 m cells; the box starts 2 mm short of the contact point (docs/closed-loop.md).
[configuration]
x = { min = 0.358, max = 0.598, count = 7 }
y = { min = -0.04, max = 0.04, count = 3 }
z = { min = 0.058, max = 0.538, count = 13 }
[material]
files = ["materials/foam.toml", "materials/suction.toml", "materials/soft_soft.toml"]
[build]
interior = "none"
robust = true
TOML
$IMPACT tables build "$OUT/grid.toml" -o "$OUT/demo.table" --force
$IMPACT tables verify "$OUT/demo.table" --samples 60 --certify
$IMPACT tables inspect "$OUT/demo.table"
$IMPACT tables plot "$OUT/demo.table" -o "$OUT/figures/table_map.png" --force

step "5/6 Fig. 4 experiment in simulation: impact-aware vs baseline, 0.46 m above the foam"
echo "-- safe speed looked up every cycle in the table (the runtime's way)"
$IMPACT simulate impact --table "$OUT/demo.table" --label foam --height 0.46 \
  --plot "$OUT/figures/fig4_table.png" --log "$OUT/fig4_table_run.mcap" --log-format mcap --force \
  --json > "$OUT/fig4_table.json"
echo "-- safe speed from the MPC solved every 1 ms cycle (the paper's way)"
$IMPACT simulate impact --material "$OUT/materials/foam.toml" --contact 0.45,0,0.3 --height 0.46 \
  --plot "$OUT/figures/fig4_foam.png" --log "$OUT/fig4_run.mcap" --log-format mcap --force \
  --json > "$OUT/fig4.json"
for j in "$OUT/fig4_table.json" "$OUT/fig4.json"; do
$PY - "$j" <<'PYTHON'
import json, sys
r = json.load(open(sys.argv[1]))
print(json.dumps({k: r[k] for k in r if not isinstance(r[k], (list, dict))}, indent=2))
PYTHON
done

step "6/6 safety campaign: short, at the table's speed (foam)"
$IMPACT simulate campaign --table "$OUT/demo.table" --label foam --n 6 --json > "$OUT/campaign.json"
$PY - "$OUT/campaign.json" <<'PYTHON'
import json, sys
r = json.load(open(sys.argv[1]))
print(json.dumps({k: r[k] for k in ("runs", "violations") if k in r}, indent=2))
PYTHON

step "summary"
$PY - "$OUT" <<'PYTHON'
import json, pathlib, sys, tomllib
out = pathlib.Path(sys.argv[1])
for m in sorted((out / "materials").glob("*.toml")):
    doc = tomllib.loads(m.read_text())
    mat, fit = doc["material"], doc.get("fit", {})
    print(f"material {mat['name']:<10} k = {mat['stiffness']:8.1f} N/m  d = {mat['damping']:6.2f} N s/m  "
          f"z_max = {mat['max_penetration']} m  (k 95 %: {fit.get('stiffness_ci95')})")
for name in ("fig4_table.json", "fig4.json"):
    r = json.loads((out / name).read_text())
    run, base = r["run"], r["baseline"]["run"]
    print(f"{r['speed_source']}: contact at {run['contact_time_s']:.3f} s, pre-impact {run['pre_impact_velocity_m_s']:.3f} m/s "
          f"({r['pre_impact_over_optimum']:.3f} of the optimum {r['planner_optimum_at_contact_m_s']:.3f} m/s); "
          f"baseline contact at {base['contact_time_s']:.3f} s: ratio {r['contact_time_ratio']:.3f}; "
          f"largest ratios to limits {({k: round(v, 3) for k, v in run['limits']['largest'].items()})}")
camp = json.loads((out / "campaign.json").read_text())
print("campaign:", {k: camp[k] for k in ("runs", "violations")})
print("figures:")
for f in sorted((out / "figures").glob("*.png")):
    print("  ", f)
PYTHON
