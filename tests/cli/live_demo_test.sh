#!/usr/bin/env bash
# The README's main job as a test, through the real programs and real sockets: `serve` on free
# ports, `replay` feeding fake sessions from the mocap fixtures over gRPC and then over UDP,
# `subscribe` recording JSON lines, SIGTERM shutdown. A small model keeps it quick.
set -euo pipefail
bin="$1"
model="$2"
root="$(cd "$(dirname "$0")/../.." && pwd)"
work=$(mktemp -d)
trap '[ -z "${serve:-}" ] || kill "$serve" 2>/dev/null; rm -rf "$work"' EXIT
for transport in grpc udp; do
  BUILD_DIR="$(dirname "$(dirname "$bin")")" MODEL="$model" TRANSPORT=$transport KEEP_POSES="$work/poses-$transport.jsonl" \
    BVH_PREFIX="$work/bvh-$transport" \
    bash "$root/deploy/scripts/live-demo" 3 2 > "$work/demo-$transport.log" 2>&1 || { cat "$work/demo-$transport.log"; exit 1; }
  grep -q "replay done" "$work/demo-$transport.log"
  grep -q "\[daemon\] \[info\] stopped" "$work/demo-$transport.log"
  n=$(wc -l < "$work/poses-$transport.jsonl")
  # 2 sessions x 3 s x 60 Hz = 360 model frames; allow for start-up and skipped frames.
  [ "$n" -ge 150 ] || { echo "only $n poses over $transport"; cat "$work/demo-$transport.log"; exit 1; }
  head -1 "$work/poses-$transport.jsonl" | grep -q '"joints":\[{"p":\['
  head -1 "$work/poses-$transport.jsonl" | grep -q '"error_deg"'
  # Each session recorded as BVH too (Blender opens it).
  ls "$work"/bvh-$transport-*.bvh > "$work/bvh-list.txt"
  [ "$(wc -l < "$work/bvh-list.txt")" -eq 2 ]
  head -1 "$(head -1 "$work/bvh-list.txt")" | grep -q HIERARCHY
  echo "$transport: $n poses"
done
# A config error is reported with the key, and the daemon exits non-zero.
if "$bin" serve --set grpc.lisen=x > "$work/bad.log" 2>&1; then echo "bad config accepted"; exit 1; fi
grep -q "unknown option 'grpc.lisen'" "$work/bad.log"
"$bin" serve --print-reference > "$work/ref.md"
grep -q "sessions.idle_timeout_s" "$work/ref.md"
# docs/configuration.md ends with that same table: it cannot drift from the option table.
diff <(sed -n '/^| key | default | meaning |$/,$p' "$root/docs/configuration.md") "$work/ref.md" \
  || { echo "docs/configuration.md is stale: regenerate its table with serve --print-reference"; exit 1; }
# A session recorded by the daemon (recording.dir) replays with `replay --recording`.
"$bin" serve --listen 127.0.0.1:0 --udp-port 0 --metrics-port 0 --ready-file "$work/rec-ready.json" \
  --model "$model" --set recording.dir="$work/rec" --log-level warn > "$work/rec-serve.log" 2>&1 &
serve=$!
for _ in $(seq 300); do [ -f "$work/rec-ready.json" ] && break; sleep 0.1; done
port=$(sed -E 's/.*"grpc_port": ([0-9]+).*/\1/' "$work/rec-ready.json")
"$bin" replay --target "127.0.0.1:$port" --sessions 1 --height 1.7 > "$work/rec-1.log" 2>&1
recording=$(ls "$work"/rec/*.fprec | head -1)
"$bin" replay --target "127.0.0.1:$port" --recording "$recording" --fast --height 1.7 > "$work/rec-2.log" 2>&1 \
  || { cat "$work/rec-2.log"; exit 1; }
grep -qE "replay done: [1-9][0-9]* frames sent, [1-9][0-9]* poses received" "$work/rec-2.log" \
  || { cat "$work/rec-2.log"; exit 1; }
kill -TERM "$serve"
wait "$serve"
serve=
echo "recording: $(grep 'replay done' "$work/rec-2.log")"
