#!/usr/bin/env bash
# SIGKILL the daemon mid-stream and start it again on the same port (first picked free with
# port 0): `replay --reconnect` opens a new session and poses flow again within 2 s of the new
# daemon being ready, and `subscribe --reconnect` resubscribes and sees the new session.
set -euo pipefail
bin="$1"
model="$2"
data="$3"
work=$(mktemp -d)
trap 'kill -KILL ${serve:-} ${replay:-} ${sub:-} 2>/dev/null || true; rm -rf "$work"' EXIT
start_daemon() {  # LISTEN READY_FILE
  "$bin" serve --listen "$1" --udp-port 0 --metrics-port 0 --model "$model" --ready-file "$2" \
    --set sessions.idle_timeout_s=5 --set logging.level=warn >>"$work/serve.log" 2>&1 &
  serve=$!
  for _ in $(seq 300); do [ -f "$2" ] && return 0; sleep 0.05; done
  echo "the daemon did not come up"; cat "$work/serve.log"; exit 1
}
field() { sed -E "s/.*\"$1\": ([0-9]+).*/\\1/" "$2"; }
metric() { curl -s "http://127.0.0.1:$1/metrics" | awk -v n="$2" '$1 == n { print $2 }'; }

start_daemon 127.0.0.1:0 "$work/ready1.json"
port=$(field grpc_port "$work/ready1.json")
"$bin" subscribe --target "127.0.0.1:$port" --room kr --seconds 9 --reconnect --json \
  >"$work/poses.jsonl" 2>"$work/sub.log" &
sub=$!
sleep 0.3
"$bin" replay --target "127.0.0.1:$port" --room kr --sessions 1 --seconds 8 --reconnect \
  --data "$data/bandai_walk_active_024_first30.bvh" >"$work/replay.log" 2>&1 &
replay=$!
mport=$(field metrics_port "$work/ready1.json")
for _ in $(seq 100); do [ "$(metric "$mport" fisherposer_poses_published_total)" -gt 30 ] && break; sleep 0.05; done
[ "$(metric "$mport" fisherposer_poses_published_total)" -gt 30 ] \
  || { echo "no poses before the kill"; cat "$work/replay.log"; exit 1; }
kill -KILL "$serve"
wait "$serve" 2>/dev/null || true
sleep 0.5
start_daemon "127.0.0.1:$port" "$work/ready2.json"
mport=$(field metrics_port "$work/ready2.json")
ready=$(date +%s.%N)
took=
for _ in $(seq 100); do
  n=$(metric "$mport" fisherposer_poses_published_total)
  if [ "${n:-0}" -gt 0 ]; then took=$(awk -v a="$ready" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }'); break; fi
  sleep 0.05
done
[ -n "$took" ] || { echo "no poses after the restart"; cat "$work/replay.log"; exit 1; }
echo "poses again ${took} s after the restarted daemon was ready"
awk -v t="$took" 'BEGIN { exit !(t < 2.0) }' || { echo "took ${took} s (goal < 2 s)"; exit 1; }
wait "$replay"
wait "$sub" || true
grep -q "1 reconnects" "$work/replay.log" || { echo "replay did not reconnect"; cat "$work/replay.log"; exit 1; }
grep -q "resubscribed" "$work/sub.log" || { echo "subscribe did not resubscribe"; cat "$work/sub.log"; exit 1; }
first=$(head -1 "$work/poses.jsonl" | sed -E 's/.*"session_id":"([0-9a-f]+)".*/\1/')
second=$(tail -1 "$work/poses.jsonl" | sed -E 's/.*"session_id":"([0-9a-f]+)".*/\1/')
[ "$first" != "$second" ] || { echo "the subscriber saw no new session"; exit 1; }
echo "replay: $(grep 'replay done' "$work/replay.log")"
echo "subscriber: $(wc -l <"$work/poses.jsonl") poses, sessions $first then $second"
kill -TERM "$serve"
wait "$serve"
serve=
