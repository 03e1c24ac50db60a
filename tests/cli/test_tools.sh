#!/usr/bin/env bash
# CLI behaviour of rig-synth and rig-estimate: a working round trip and the documented errors.
# usage: test_tools.sh BIN_DIR SOURCE_DIR
set -u
bin=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

# expect CODE PATTERN -- COMMAND...: exit code and a stderr/stdout substring.
expect() {
  local code=$1 pattern=$2
  shift 3
  local out rc
  out=$("$@" 2>&1)
  rc=$?
  if [ "$rc" -ne "$code" ] || ! grep -qF -- "$pattern" <<<"$out"; then
    echo "FAIL: $* -> exit $rc (want $code), output:"
    echo "$out" | head -5
    echo "      expected to contain: $pattern"
    failures=$((failures + 1))
  fi
}

expect 0 "records over" -- "$bin/rig-synth" --surface carpet --height 0.4 --duration 1.5 --seed 3 --out "$tmp/rec"
for f in rec.rslog rec_truth.csv rec_imu.csv; do
  [ -s "$tmp/$f" ] || { echo "FAIL: rig-synth did not write $f"; failures=$((failures + 1)); }
done
expect 0 "batrig filtered" -- "$bin/rig-estimate" "$tmp/rec.rslog" --truth "$tmp/rec_truth.csv" --imu "$tmp/rec_imu.csv" --out "$tmp/est.csv"
head -1 "$tmp/est.csv" | grep -q '^index,t_s,' || { echo "FAIL: estimates CSV header"; failures=$((failures + 1)); }

expect 2 "cannot open log '$tmp/missing.rslog'" -- "$bin/rig-estimate" "$tmp/missing.rslog"
expect 2 "no log given" -- "$bin/rig-estimate"
expect 2 "unknown option '--frobnicate'" -- "$bin/rig-estimate" "$tmp/rec.rslog" --frobnicate
expect 2 "--odr must be 2, 4, 8, 16 or 32" -- "$bin/rig-estimate" "$tmp/rec.rslog" --odr 3
expect 2 "sensor id 5 is not in the log header" -- "$bin/rig-estimate" "$tmp/rec.rslog" --sensor-b 5
expect 2 "no column 'speed'" -- "$bin/rig-estimate" "$tmp/rec.rslog" --truth "$tmp/rec_truth.csv" --truth-column speed
expect 2 "amplitude data only" -- "$bin/rig-estimate" "$src/protocols/vectors/redswallow_chirp_amp.rslog"
printf 'hello\r\nworld\r\n' >"$tmp/empty.rslog"
expect 2 "no chlog records" -- "$bin/rig-estimate" "$tmp/empty.rslog"
# A garbled line inside a good log is reported with its line number and skipped.
awk 'NR==40 {print "chlog, 1, 0.5, 0, 1, garbage"; next} {print}' "$tmp/rec.rslog" >"$tmp/garbled.rslog"
expect 0 ":40: chlog line has 6 fields, needs at least 9" -- "$bin/rig-estimate" "$tmp/garbled.rslog"

expect 2 "--out PREFIX is required" -- "$bin/rig-synth" --surface table
expect 2 "no surface file" -- "$bin/rig-synth" --surface velvet --out "$tmp/x"
expect 2 "option --height: 'tall' is not a number" -- "$bin/rig-synth" --height tall --out "$tmp/x"
expect 2 "cannot open file" -- "$bin/rig-synth" --scenario "$tmp/none.json" --out "$tmp/x"
echo '{"name": "x", "surface": "table", "height_m": 0.5, "pulses": {"samples": 500}}' >"$tmp/bad.json"
expect 2 "field 'pulses.samples'" -- "$bin/rig-synth" --scenario "$tmp/bad.json" --out "$tmp/x"
echo '{"name": "x",' >"$tmp/broken.json"
expect 2 "not valid JSON" -- "$bin/rig-synth" --scenario "$tmp/broken.json" --out "$tmp/x"

# rig-sim refuses bad options and configuration with a one-line reason and exit status 2.
expect 2 "--config FILE is required" -- "$bin/rig-sim"
expect 2 "unknown option '--turbo'" -- "$bin/rig-sim" --config "$src/fixtures/sim.json" --turbo
expect 2 "cannot open file" -- "$bin/rig-sim" --config "$tmp/none.json"
expect 2 "--seed 'abc' is not a number" -- "$bin/rig-sim" --config "$src/fixtures/sim.json" --seed abc
sed 's/"height_m": 0.56/"height_m": -3/' "$src/fixtures/sim.json" >"$tmp/sim_bad.json"
cp -r "$src/fixtures/surfaces" "$tmp/surfaces"
expect 2 "field 'world.height_m'" -- "$bin/rig-sim" --config "$tmp/sim_bad.json"
sed 's/"surface": "table"/"surface": "velvet"/' "$src/fixtures/sim.json" >"$tmp/sim_bad2.json"
expect 2 "unknown surface 'velvet'" -- "$bin/rig-sim" --config "$tmp/sim_bad2.json"

# rigd and rigctl: bad input refused before anything moves.
expect 2 "--bench FILE is required" -- "$bin/rigd"
expect 2 "give at most one of --run, --resume, --dry-run" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --run "$src/fixtures/sweeps/demo.json" --dry-run "$src/fixtures/sweeps/demo.json"
expect 2 "unknown option '--control'" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --control x
expect 2 "--seed must be a whole number >= 0, not 'x'" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --seed x --dry-run "$src/fixtures/sweeps/demo.json"
expect 2 "--dry-run: must not be empty" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --dry-run ""
expect 2 "--http must be ADDR:PORT with a port in 0..65535, not '127.0.0.1:99999'" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --http 127.0.0.1:99999
sed 's/"baseline_m": 0.038/"baseline_m": 7/' "$src/fixtures/bench-sim.json" >"$tmp/bench_bad.json"
expect 2 "field 'evalkit.baseline_m'" -- "$bin/rigd" --bench "$tmp/bench_bad.json" --dry-run "$src/fixtures/sweeps/demo.json"
sed 's/"x_from_mm": -600/"x_from_mm": -795/' "$src/fixtures/sweeps/demo.json" >"$tmp/sweep_far.json"
expect 2 "cannot run on this bench" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --dry-run "$tmp/sweep_far.json"
echo '{"name": "x", "axes": {"surface": ["table"]}}' >"$tmp/sweep_bad.json"
expect 2 "field 'axes.height_m'" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --dry-run "$tmp/sweep_bad.json"
expect 0 '"changeovers"' -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --dry-run "$src/fixtures/sweeps/paper.json"
expect 2 "no unfinished run of sweep 'demo'" -- "$bin/rigd" --bench "$src/fixtures/bench-sim.json" --resume "$src/fixtures/sweeps/demo.json" --db "$tmp/empty.sqlite"
expect 3 "cannot reach rigd at http://127.0.0.1:1" -- "$bin/rigctl" --url http://127.0.0.1:1 status
expect 2 "bad --url 'ftp://x'" -- "$bin/rigctl" --url ftp://x status
expect 2 "Usage: rigctl" -- "$bin/rigctl"

[ "$failures" -eq 0 ] && echo "cli tools: all checks passed"
exit "$failures"
