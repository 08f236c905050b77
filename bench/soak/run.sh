#!/usr/bin/env bash
# bench/soak/run.sh — the soak run of issue #21 (item 8): `ocp demo`'s closed loop (the orange
# arm, Table 4.2's commands cycled) for 10 simulated minutes with measurement noise, joint and
# input disturbances and a plant parameter mismatch (bench/soak/orange_arm_soak.ocp), once per
# controller, on the CPU; resident memory sampled while it runs, solve-time tail and NaN check
# afterwards. See bench/soak/README.md.
#
#   bash bench/soak/run.sh [--minutes M] [--out DIR] [--controllers qp,nempc] [--interval S]
#                          [--plant-rate HZ] [--rss-threshold PCT] [--ocp BIN]
#
# Exit status: 0 when every controller passed; 1 when one failed (the demo exited non-zero, a
# NaN/inf in its trajectory, the plant diverged, missing controller calls, or RSS grew by more
# than --rss-threshold % of its 20 %-mark value between the 20 % mark and the end, net of what
# the trajectory record itself takes); 2 on a usage error.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
minutes=10
out=""
controllers="qp,nempc"
interval=0.1
plant_rate=200
threshold=5
ocp="$repo/target/release/ocp"

usage() { sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --minutes) minutes="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --controllers) controllers="$2"; shift 2 ;;
    --interval) interval="$2"; shift 2 ;;
    --plant-rate) plant_rate="$2"; shift 2 ;;
    --rss-threshold) threshold="$2"; shift 2 ;;
    --ocp) ocp="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run.sh: unknown argument $1" >&2; usage >&2; exit 2 ;;
  esac
done
seconds="$(python3 -c "import sys; m=float(sys.argv[1]); assert m > 0; print(f'{60*m:g}')" "$minutes" 2>/dev/null)" \
  || { echo "run.sh: --minutes: expected a positive number, got $minutes" >&2; exit 2; }
[[ -x "$ocp" ]] || { echo "run.sh: no executable $ocp (build it: cargo build --release -p ocp)" >&2; exit 2; }
[[ -n "$out" ]] || out="/tmp/ocp-soak-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$out"
out="$(cd "$out" && pwd)"

# A private copy of the binary, so that a rebuild during the run cannot swap it underneath.
cp "$ocp" "$out/ocp"
{
  echo "date:        $(date -Is)"
  echo "host:        $(uname -n), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //')"
  echo "load:        $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "binary:      $ocp ($(stat -c '%y' "$ocp"), sha256 $(sha256sum "$ocp" | cut -c1-16))"
  echo "commit:      $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?')$(git -C "$repo" diff --quiet HEAD 2>/dev/null || echo ' (+ uncommitted changes)')"
  echo "simulated:   $seconds s per controller; controllers $controllers; plant RK4 at $plant_rate Hz; RSS every $interval s"
} | tee "$out/run-info.txt"

scenario="$out/orange_arm_soak.ocp"
python3 "$here/soak.py" scenario "$here/orange_arm_soak.ocp" "$scenario" "$seconds"
"$out/ocp" check "$scenario" > "$out/check.txt" 2>&1 || { cat "$out/check.txt" >&2; echo "run.sh: $scenario does not check" >&2; exit 1; }

status=0
IFS=',' read -r -a kinds <<< "$controllers"
for kind in "${kinds[@]}"; do
  dir="$out/$kind"
  rm -rf "$dir"
  mkdir -p "$dir"
  echo
  echo "== $kind: ocp demo --controllers $kind --device cpu, $seconds s simulated (started $(date +%T)) =="
  set +e
  python3 "$here/soak.py" run "$dir" "$interval" -- \
    "$out/ocp" demo --file "$scenario" --hold 20 --plant-rate "$plant_rate" \
    --controllers "$kind" --device cpu --out "$dir/demo"
  rc=$?
  python3 "$here/soak.py" analyze "$dir" "$kind" "$seconds" "$threshold" | tee "$dir/report.txt"
  arc=${PIPESTATUS[0]}
  set -e
  if [[ $rc -ne 0 || $arc -ne 0 ]]; then
    status=1
    [[ -s "$dir/demo.stderr" ]] && { echo "  demo stderr (last lines):"; tail -n 5 "$dir/demo.stderr" | sed 's/^/    /'; }
  fi
done

echo
{
  for kind in "${kinds[@]}"; do cat "$out/$kind/report.txt"; echo; done
} > "$out/report.txt"
if [[ $status -eq 0 ]]; then
  echo "soak: PASS ($controllers, $seconds s simulated each); figures in $out/report.txt, $out/*/figures.json"
else
  echo "soak: FAIL; see $out/report.txt"
fi
exit $status
