#!/bin/bash
# vcan-vm-run.sh: the guest side of `make test-vcan` (mk/vcan.mk boots a
# virtme-ng VM over the live filesystem, TCG, and runs this as root in it).
#
# Makes a real vcan0 and checks the SocketCAN path end to end:
#   vcan0     modprobe vcan, ip link add/up vcan0
#   bus       armproto.bus picks socketcan:vcan0 by itself (no ARMHIL_* set)
#   pytest    tests/port/test_can_link.py -k socketcan, round trip not skipped
#   demo      armctl demo (the rig, --bus auto) on vcan0, one reachable and one
#             unreachable goal: reached / rejected, firmware and plant on
#             socketcan:vcan0, frames really crossed vcan0, no send errors
#   run       armctl run (make run's stack: firmware and plant processes) in
#             lockstep on vcan0, and `armctl goal --wait` from outside it
# Prints one PASS/FAIL line per step and a closing "N passed, N failed";
# exits non-zero when any step failed. Everything is several times slower under
# TCG (importing python-can ~10 s): the timeouts are generous, nothing is timed.
#
# Writes to build/ (mapped read-write into the guest): vcan_goals.csv,
# vcan_demo.json, vcan_demo.rrd, vcan-pytest.log, vcan-demo.log (and the
# demo's firmware.log where it says), vcan-run.log, vcan-goal.log,
# vcan-vm-result.txt; vcan-run/ is the guest's .run/.
set -u
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
BUILD=${BUILD:-build}
PYTEST_TIMEOUT=${VCAN_PYTEST_TIMEOUT:-1200}
DEMO_TIMEOUT=${VCAN_DEMO_TIMEOUT:-2400}
# armctl run's wait for each start-up step (configs/bus.toml says 60 s, for a
# real machine; under TCG a CI run once waited more than 60 s for the stack)
STARTUP_TIMEOUT=${VCAN_STARTUP_TIMEOUT:-900}
RESULT=$BUILD/vcan-vm-result.txt

if [ "${ARMHIL_IN_VM:-0}" != 1 ]; then
    echo "vcan-vm-run: runs inside the VM that 'make test-vcan' boots (ARMHIL_IN_VM=1)" >&2
    exit 2
fi
# The test is about auto-selection: nothing from the host may pre-empt it.
unset ARMHIL_INTERFACE ARMHIL_CHANNEL ARMHIL_NETNS ARMHIL_ALLOW_REAL_NETWORK ARMHIL_FORCE_NETNS
export PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1

passed=0 failed=0
: > "$RESULT"
say() { echo "vcan-vm: $*"; }
record() {  # record PASS|FAIL NAME DETAIL
    local line
    line=$(printf '%-4s %-8s %s' "$1" "$2" "$3")
    say "$line"
    echo "$line" >> "$RESULT"
    if [ "$1" = PASS ]; then passed=$((passed + 1)); else failed=$((failed + 1)); fi
}
elapsed() { echo "$(( $(date +%s) - $1 )) s"; }
vcan_packets() {  # "rx tx" packet counters of vcan0
    ip -s -j link show vcan0 | "$BIN/python" -c \
        'import json,sys; s=json.load(sys.stdin)[0]["stats64"]; print(s["rx"]["packets"], s["tx"]["packets"])'
}

say "guest kernel $(uname -r), $(nproc) CPUs, $(awk '/MemTotal/ {print int($2/1024) " MiB"}' /proc/meminfo)"

# ------------------------------------------------------------------- vcan0
t0=$(date +%s)
if out=$( { modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0; } 2>&1 ); then
    record PASS vcan0 "$(ip -br link show vcan0 | tr -s ' ') ($(elapsed "$t0"))"
else
    record FAIL vcan0 "$out"
    say "$passed passed, $failed failed"
    exit 1
fi

# --------------------------------------------------------------------- bus
t0=$(date +%s)
if out=$("$BIN/python" -c '
from armproto.bus import link_spec, resolve
i, c = resolve()
print(f"resolve() = {i}:{c}, firmware --can {link_spec(i, c)}")
raise SystemExit(0 if (i, c) == ("socketcan", "vcan0") else 1)' 2>&1); then
    record PASS bus "$out ($(elapsed "$t0"))"
else
    record FAIL bus "$(echo "$out" | tail -n 3 | tr '\n' ' ')"
fi

# ------------------------------------------------------------------ pytest
t0=$(date +%s)
say "pytest tests/port/test_can_link.py -k socketcan (timeout ${PYTEST_TIMEOUT} s)"
timeout -k 30 "$PYTEST_TIMEOUT" "$BIN/python" -m pytest -q -rA -p no:cacheprovider \
    tests/port/test_can_link.py -k socketcan > "$BUILD/vcan-pytest.log" 2>&1
rc=$?
sed 's/^/  | /' "$BUILD/vcan-pytest.log"
last=$(grep -E '(passed|failed|error|skipped|deselected)' "$BUILD/vcan-pytest.log" | tail -n 1)
if [ $rc -eq 0 ] && grep -q '^PASSED .*::test_socketcan_round_trip_on_vcan0' "$BUILD/vcan-pytest.log" \
        && ! grep -q '^SKIPPED' "$BUILD/vcan-pytest.log"; then
    record PASS pytest "$last ($(elapsed "$t0"))"
else
    [ $rc -eq 124 ] && last="timed out after ${PYTEST_TIMEOUT} s"
    record FAIL pytest "rc $rc: ${last:-no summary} (round trip must pass, nothing skipped; $BUILD/vcan-pytest.log)"
fi

# -------------------------------------------------------------------- demo
t0=$(date +%s)
printf '1.2,0.5,1.4\n3,1,1\n' > "$BUILD/vcan_goals.csv"
rm -f "$BUILD/vcan_demo.json" "$BUILD/vcan_demo.rrd"
before=$(vcan_packets)
say "demo on vcan0: goals 1.2,0.5,1.4 (reachable) and 3,1,1 (unreachable) (timeout ${DEMO_TIMEOUT} s)"
timeout -k 30 "$DEMO_TIMEOUT" "$BIN/armctl" demo --bus auto --goals "$BUILD/vcan_goals.csv" \
    --summary "$BUILD/vcan_demo.json" --rrd "$BUILD/vcan_demo.rrd" --logs "$BUILD/demo-logs" \
    > "$BUILD/vcan-demo.log" 2>&1
rc=$?
after=$(vcan_packets)
# the firmware's log: where the demo says it put it (the plant runs in the demo's process)
LOGS=$(sed -n 's/^demo: logs in //p' "$BUILD/vcan-demo.log" | tail -n 1)
LOGS=${LOGS:-"(the demo printed no log directory)"}
sed 's/^/  | /' "$BUILD/vcan-demo.log"
for f in "$LOGS/firmware.log"; do
    [ -f "$f" ] && sed "s#^#  | $(basename "$f"): #" "$f"
done
say "vcan0 packets rx/tx before the demo: $before, after: $after"
problems=()
[ $rc -eq 0 ] || problems+=("exit code $rc$([ $rc -eq 124 ] && echo " (timed out after ${DEMO_TIMEOUT} s)")")
grep -q '^demo: lockstep rig on socketcan vcan0' "$BUILD/vcan-demo.log" \
    || problems+=("the demo (its plant) did not pick socketcan vcan0")
grep -q 'on socketcan:vcan0$' "$LOGS/firmware.log" 2>/dev/null \
    || problems+=("firmware not on socketcan:vcan0")
stop=$(grep 'armfw: stopped:' "$LOGS/firmware.log" 2>/dev/null | tail -n 1)
case "$stop" in
    *" 0 send errors"*) ;;
    "") problems+=("no firmware stop line") ;;
    *) problems+=("firmware: ${stop#armfw: }") ;;
esac
# Frames crossed vcan0 (a vcan's counters count what was sent on it).
read -r _ tx0 <<< "$before"; read -r _ tx1 <<< "$after"
[ "${tx1:-0}" -gt $(( ${tx0:-0} + 1000 )) ] || problems+=("only $(( ${tx1:-0} - ${tx0:-0} )) frames on vcan0")
verdict=$("$BIN/python" - "$BUILD/vcan_demo.json" <<'EOF' 2>&1
import json, sys
try:
    g = json.load(open(sys.argv[1]))["goals"]
except Exception as e:
    print(f"no summary: {e}"); sys.exit(1)
ok = (len(g) == 2 and g[0]["goal"] == [1.2, 0.5, 1.4] and g[0]["status"] == "reached"
      and g[1]["goal"] == [3.0, 1.0, 1.0] and g[1]["status"] == "rejected")
print(f"reachable: {g[0]['status']} (error {g[0]['error_mm']} mm, {g[0]['time_s']} s simulated); "
      f"unreachable: {g[1]['status']} ({g[1]['reason']})" if len(g) == 2 else f"{len(g)} goals")
sys.exit(0 if ok else 1)
EOF
) || problems+=("summary: $verdict")
[ -s "$BUILD/vcan_demo.rrd" ] || problems+=("no recording $BUILD/vcan_demo.rrd")
if [ ${#problems[@]} -eq 0 ]; then
    record PASS demo "$verdict; $(( tx1 - tx0 )) frames on vcan0 ($(elapsed "$t0"))"
else
    record FAIL demo "$(IFS=';'; echo "${problems[*]}") ($BUILD/vcan-demo.log, $LOGS/)"
fi

# --------------------------------------------------------------------- run
# make run's stack (firmware and plant as processes) on vcan0, a goal from outside
t0=$(date +%s)
say "armctl run in lockstep on vcan0, armctl goal --wait beside it (timeout ${DEMO_TIMEOUT} s)"
ARMHIL_RUN_ROOT=$BUILD/vcan-run "$BIN/armctl" run --mode lockstep --rtf 0 --viewer none \
    --startup-timeout "$STARTUP_TIMEOUT" --rrd "$BUILD/vcan_run.rrd" > "$BUILD/vcan-run.log" 2>&1 &
run_pid=$!
problems=()
for _ in $(seq 1 "$DEMO_TIMEOUT"); do
    grep -q '^armhil: running' "$BUILD/vcan-run.log" && break
    kill -0 "$run_pid" 2>/dev/null || break
    sleep 1
done
if grep -q '^armhil: running' "$BUILD/vcan-run.log"; then
    timeout -k 30 "$DEMO_TIMEOUT" "$BIN/armctl" goal 1.2 0.5 1.4 --wait --timeout 120 \
        > "$BUILD/vcan-goal.log" 2>&1 || problems+=("armctl goal: $(tail -n 1 "$BUILD/vcan-goal.log")")
    grep -q 'reached' "$BUILD/vcan-goal.log" || problems+=("the goal was not reached")
else
    problems+=("the stack did not come up")
    for f in "$BUILD"/vcan-run/default/*/plant.log "$BUILD"/vcan-run/default/*/firmware.log; do
        [ -f "$f" ] && { echo "  | ${f#"$BUILD"/}:"; tail -n 15 "$f" | sed 's/^/  |   /'; }
    done
fi
kill -TERM "$run_pid" 2>/dev/null; wait "$run_pid"
sed 's/^/  | /' "$BUILD/vcan-run.log" "$BUILD/vcan-goal.log" 2>/dev/null
grep -q '^armhil: on socketcan vcan0' "$BUILD/vcan-run.log" || problems+=("the stack did not pick socketcan vcan0")
if [ ${#problems[@]} -eq 0 ]; then
    record PASS run "$(grep -m1 reached "$BUILD/vcan-goal.log") ($(elapsed "$t0"))"
else
    record FAIL run "$(IFS=';'; echo "${problems[*]}") ($BUILD/vcan-run.log)"
fi

say "$passed passed, $failed failed"
echo "$passed passed, $failed failed" >> "$RESULT"
[ $failed -eq 0 ]
