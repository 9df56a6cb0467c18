#!/usr/bin/env bash
# catoa's per-ToA bound + gradient (N = 10^4, M = 100, D = 8, full batch) against GPflow 2.11's
# heteroscedastic SVGP (benches/peers/gpflow_hetero.py: one Adam step on the same sizes),
# alternately, ROUNDS rounds in one window, then the ratio of the medians.
# Makes its own venv (about 600 MB downloaded) with pinned versions; needs python3.11.
# Not part of CI. Usage: benches/peers/run.sh [ROUNDS, default 3]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds="${1:-3}"
venv="${CATOA_PEER_VENV:-target/peers-venv}"
python="${PYTHON:-python3.11}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check \
    tensorflow==2.18.1 tf-keras==2.18.0 tensorflow-probability==0.25.0 gpflow==2.11.2 numpy==1.26.4
fi
cargo bench -p calib --bench bounds --no-run
work="$(mktemp -d)"
ours=() peer=()
for r in $(seq 1 "$rounds"); do
  CATOA_PERF_JSON="$work/ours.json" cargo bench -q -p calib --bench bounds -- "per-ToA" > "$work/ours.log"
  ms=$(python3 -c "import json,sys; b=json.load(open(sys.argv[1]))['benchmarks']; print(b[0]['median_ns']/1e6)" "$work/ours.json")
  ours+=("$ms")
  pm=$("$venv/bin/python" benches/peers/gpflow_hetero.py | awk '/^median_ms/ {print $2}')
  peer+=("$pm")
  printf "round %s: catoa %.1f ms, gpflow %.1f ms\n" "$r" "$ms" "$pm"
done
python3 - "${ours[*]}" "${peer[*]}" <<'PY'
import statistics, sys
ours = [float(x) for x in sys.argv[1].split()]
peer = [float(x) for x in sys.argv[2].split()]
mo, mp = statistics.median(ours), statistics.median(peer)
print(f"median catoa {mo:.1f} ms (range {min(ours):.1f}-{max(ours):.1f}), "
      f"gpflow {mp:.1f} ms (range {min(peer):.1f}-{max(peer):.1f}); gpflow / catoa = {mp / mo:.2f}")
PY
