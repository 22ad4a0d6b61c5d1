#!/usr/bin/env bash
# Runs the unpacked package tree ROOT (dpkg -x) as the robot would: called by test_installed.sh
# from /, with a clean environment. usage: run_installed.sh ROOT
set -euo pipefail
root=$1
bin=$root/usr/bin
conf=$root/etc/overstep/overstepd.yaml
log=$(mktemp /tmp/overstepd-installed.XXXXXX.log)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -f "$log"; }
trap cleanup EXIT
fail() { echo "run installed: FAILED: $*" >&2; [ -s "$log" ] && tail -n 40 "$log" >&2; exit 1; }
env | grep -q '^OVERSTEP_' && fail "OVERSTEP_* variables are set"

# The installed configuration is valid as shipped.
out=$("$bin/overstepd" --check-config --config "$conf") || fail "--check-config: $out"
[ "$out" = "$conf: ok" ] || fail "--check-config printed: $out"

# The CLI finds the packaged data by itself, and says where it looked when something is missing.
"$bin/overstep" model --robot lola >/dev/null 2>"$log" || fail "overstep model --robot lola"
if "$bin/overstep" model --robot no_such_robot >/dev/null 2>"$log"; then fail "an unknown robot was accepted"; fi
grep -qF "$root/usr/share/overstep/robots/no_such_robot/robot.yaml" "$log" ||
  fail "the error does not say where it looked: $(cat "$log")"

# systemd-analyze verify of the installed unit; its programs are checked in the unpacked tree.
unit=$root/lib/systemd/system/overstepd.service
grep -qx "ExecStart=/usr/bin/overstepd --config /etc/overstep/overstepd.yaml" "$unit" || fail "ExecStart of $unit"
grep -qx "Documentation=file:///usr/share/doc/overstep/README.md" "$unit" || fail "Documentation= of $unit"
[ -f "$root/usr/share/doc/overstep/README.md" ] || fail "the unit's documentation is not installed"
vdir=$(mktemp -d /tmp/overstep-unit.XXXXXX)
sed "s|=/usr/bin/|=$root/usr/bin/|" "$unit" >"$vdir/overstepd.service"
if ! systemd-analyze verify --man=no "$vdir/overstepd.service" >"$log" 2>&1; then
  rm -rf "$vdir"; fail "systemd-analyze verify: $(cat "$log")"
fi
rm -rf "$vdir"

# overstepd on the installed configuration (only the port moved to a free one). A port is taken
# below the kernel's ephemeral range (where the other tests' client sockets get theirs); another
# test may still bind it between our check and overstepd's listen, so a start that fails with
# "address already in use" is retried on another port.
low=$(awk '{print $1}' /proc/sys/net/ipv4/ip_local_port_range 2>/dev/null || echo 32768)
[ "$low" -gt 10100 ] || low=32768
cp "$conf" "$conf.orig"
ready=""
for attempt in 1 2 3 4 5; do
  port=""
  for p in $(shuf -i 10000-$((low - 1)) -n 50); do
    if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then port=$p; break; fi
  done
  [ -n "$port" ] || fail "no free port"
  sed "s/^  port: 8080/  port: $port/" "$conf.orig" >"$conf"
  grep -q "^  port: $port" "$conf" || fail "could not set the port"
  "$bin/overstepd" --config "$conf" >"$log" 2>&1 &
  pid=$!
  url=http://127.0.0.1:$port
  for _ in $(seq 1 900); do
    if ! kill -0 "$pid" 2>/dev/null; then
      wait "$pid" 2>/dev/null || true
      pid=""
      grep -q "address already in use" "$log" && continue 2  # raced for the port: another one
      fail "overstepd exited"
    fi
    if ready=$(curl -fsS --max-time 2 "$url/readyz" 2>/dev/null); then break 2; fi
    ready=""
    sleep 0.1
  done
  break
done
[ -n "$pid" ] || fail "overstepd exited: no free port in 5 attempts"
[ -n "$ready" ] || fail "/readyz never 200: $(curl -sS --max-time 2 "$url/readyz" || true)"
steps=0
for _ in $(seq 1 1200); do
  kill -0 "$pid" 2>/dev/null || fail "overstepd exited"
  steps=$(curl -fsS --max-time 2 "$url/metrics" | awk '$1 == "overstep_walk_steps_completed_total" {print int($2)}')
  [ "${steps:-0}" -ge 1 ] && break
  sleep 0.1
done
[ "${steps:-0}" -ge 1 ] || fail "no walked step on /metrics"
frames=$(curl -fsS --max-time 2 "$url/metrics" | awk '$1 == "overstep_perception_frames_total" {print int($2)}')
[ "${frames:-0}" -ge 1 ] || fail "no perception frame on /metrics (the bundled recording)"
kill -TERM "$pid"
code=0
wait "$pid" || code=$?
pid=""
[ "$code" -eq 0 ] || fail "overstepd exited with $code after SIGTERM"
echo "run installed: check-config ok, /readyz 200, $steps step(s) walked, $frames frame(s) perceived, unit verified"
