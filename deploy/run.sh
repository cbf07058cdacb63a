#!/usr/bin/env bash
# The README's run command: installs what is missing, builds, and runs the main job on the
# bundled studio room (README.md, "The main job"):
#   1. the studio's probe capture, its ILF, the tracker camera calibrated from rendered
#      calibration clips (a chessboard before it, the room's tags from its place) into the
#      tracking config's camera block, and a recorded tracking clip (reused from
#      out/studio/cache/ while the inputs that made them are unchanged);
#   2. `tilf serve` on them, with a fresh timeline;
#   3. a replay session of the clip through the service, waited for;
#   4. frames at several times of the timeline and one ILF slice, fetched over HTTP into
#      out/studio/.
# The service keeps running afterwards; the last lines say how to reach and stop it.
# TILF_PORT (default 8080) picks the port.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/deploy/setup.sh"
"$root/deploy/build.sh" release tilf  # the tests and benchmarks are the test command's
tilf="$root/build/release/server/tilf"
scenes="$root/deploy/scenes/studio"
scene="$scenes/scene.json"
out="$root/out/studio"
cache="$out/cache"
port=${TILF_PORT:-8080}
url="http://127.0.0.1:$port"
mkdir -p "$cache"

# A service left running by an earlier run holds the port and the timeline: stop it first. The
# pid file may outlive its process (a reboot, a kill -9) and its number be another process's
# now: only a `tilf serve` is stopped, and given 10 s before it is killed.
if [[ -f "$out/serve.pid" ]]; then
  old_pid=$(cat "$out/serve.pid")
  if [[ $old_pid =~ ^[0-9]+$ ]] && tr '\0' ' ' < "/proc/$old_pid/cmdline" 2>/dev/null |
       grep -q 'tilf serve'; then
    echo "== stopping the service of an earlier run (pid $old_pid)"
    kill "$old_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$old_pid" 2>/dev/null || break; sleep 0.2; done
    kill -9 "$old_pid" 2>/dev/null || true
  fi
fi
rm -f "$out/serve.pid"

"$tilf" version | sed -n 1p
"$tilf" scene check "$scene"

# 1. Inputs, made once: the key is the commands and the files they read (not the binary, so a
# rebuild that does not touch them reuses the cache; delete out/studio/cache to redo them).
capture=(capture synth --scene "$scene" --grid 6x2x4 --res 64x32 --spp 64 --seed 1)
build=(ilf build --scene "$scene" --representation atlas)
# The tracker camera's numbers come from calibration, not from typing: a chessboard clip and a
# clip of the room's tags rendered through the scene's tracker camera, calibrated into
# camera.json and pose.json, which the cache's tracking.json references (docs/tracking.md).
board=chessboard:9x6:0.1
calib_board=(calibrate synth --scene "$scene" --camera tracker --res 1280x720 --board "$board")
calib_tags=(calibrate synth --scene "$scene" --camera tracker --res 1280x720 --tags "$scenes/tags.json")
footage=(footage synth --scene "$scene" --trajectory "$scenes/trajectory.json"
         --config "$cache/tracking.json" --codec h264 --spp 8 --max-depth 3 --static-background
         --bloom 0.3 --blur 2 --noise 1)
key=$( { echo "${capture[*]} | ${build[*]} | ${calib_board[*]} | ${calib_tags[*]} | ${footage[*]}"
         cat "$scene" "$scenes/trajectory.json" "$scenes/tracking.json" "$scenes/tags.json"; } |
       sha256sum | cut -c1-16)
if [[ "$(cat "$cache/key" 2>/dev/null)" == "$key" && -f "$cache/room.tilf" && -f "$cache/clip.mkv" ]]; then
  echo "== 1. capture, ILF, calibration and clip: reused from $cache (key $key)"
else
  echo "== 1. capture, ILF, calibration and clip: made into $cache"
  rm -rf "$cache" && mkdir -p "$cache"
  start=$SECONDS
  "$tilf" "${capture[@]}" --out "$cache/probes"
  "$tilf" "${build[@]}" --probes "$cache/probes/probes.json" --out "$cache/room.tilf"
  "$tilf" "${calib_board[@]}" --out "$cache/calib-board"
  "$tilf" "${calib_tags[@]}" --out "$cache/calib-tags"
  "$tilf" calibrate intrinsics --source "replay://$cache/calib-board?pace=asap" --board "$board" \
    --out "$cache/camera.json" 2>&1 | grep -v '  frame '
  "$tilf" calibrate pose --source "replay://$cache/calib-tags?pace=asap" --camera "$cache/camera.json" \
    --tags "$scenes/tags.json" --out "$cache/pose.json" 2>&1 | grep -v '  tag '
  # The studio's markers, detector and thresholds, with the calibrated camera.
  python3 -c "import json,sys; c=json.load(open(sys.argv[1]))
c['camera'] = {'intrinsics': 'camera.json', 'pose': 'pose.json',
               'exposure': c['camera'].get('exposure', 1.0), 'gamma': c['camera'].get('gamma', 1.0)}
c['description'] += ' Camera block: tilf calibrate (camera.json, pose.json).'
json.dump(c, open(sys.argv[2], 'w'), indent=1)" "$scenes/tracking.json" "$cache/tracking.json"
  "$tilf" "${footage[@]}" --out "$cache/clip.mkv"
  echo "$key" >"$cache/key"
  echo "   made in $((SECONDS - start)) s"
fi
python3 -c "import json,sys; k=json.load(open(sys.argv[1])); p=json.load(open(sys.argv[2]))
c=k['calibration']; f=p['fit']; s=f['position_sigma_m']
print(f\"   tracker camera (calibrated): fx {k['fx']:.2f} fy {k['fy']:.2f} cx {k['cx']:.2f} cy {k['cy']:.2f},\"
      f\" RMS {c['rms_px']:.3f} px over {c['views_used']} views; at ({p['position'][0]:.3f},\"
      f\" {p['position'][1]:.3f}, {p['position'][2]:.3f}) m +- {1e3*max(s):.1f} mm, RMS {f['rms_px']:.3f} px\")" \
  "$cache/camera.json" "$cache/pose.json"
# An ILF of an older layout than this binary reads is rebuilt from the cached probes.
if ! "$tilf" ilf info "$cache/room.tilf" >/dev/null 2>&1; then
  echo "   $cache/room.tilf: not readable by this build (an older layout?): rebuilt from the probes"
  "$tilf" "${build[@]}" --probes "$cache/probes/probes.json" --out "$cache/room.tilf"
fi
"$tilf" ilf info "$cache/room.tilf" | sed -n 1,8p  # sed reads it all: no SIGPIPE under pipefail

# 2. The service, on a fresh timeline, in the background; its log is out/studio/serve.log.
echo "== 2. tilf serve on $url"
rm -f "$out"/timeline.sqlite*
# --media-root: sessions may replay files under the cache folder only (docs/frame-sources.md).
"$tilf" serve --ilf "$cache/room.tilf" --objects "$scenes/objects.json" \
  --db "$out/timeline.sqlite" --bind "127.0.0.1:$port" --media-root "$cache" \
  >"$out/serve.log" 2>&1 &
echo $! >"$out/serve.pid"
for _ in $(seq 600); do
  grep -q "^tilf serving" "$out/serve.log" && break
  kill -0 "$(cat "$out/serve.pid")" 2>/dev/null || { cat "$out/serve.log"; exit 1; }
  sleep 0.1
done
grep "^tilf serving" "$out/serve.log" || { cat "$out/serve.log"; exit 1; }

api() { curl -sS --fail-with-body "$@"; }
field() { python3 -c "import json,sys; print(json.load(sys.stdin)$1)"; }

# 3. A replay session of the clip: the tracker's changes enter the timeline as they happen.
echo "== 3. replay session of $cache/clip.mkv"
# A session's config comes over HTTP, where file references are refused: the calibration
# files' values are inlined into it.
body=$(python3 -c "import json,sys; c=json.load(open(sys.argv[2])); cam=c['camera']
k=json.load(open(sys.argv[3])); p=json.load(open(sys.argv[4]))
cam.update({f: k[f] for f in ('width', 'height', 'fx', 'fy', 'cx', 'cy', 'distortion')})
cam.update(position=p['position'], rotation=p['rotation'])
del cam['intrinsics'], cam['pose']
print(json.dumps({'source': 'replay://' + sys.argv[1], 'config': c}))" \
  "$cache/clip.mkv" "$cache/tracking.json" "$cache/camera.json" "$cache/pose.json")
session=$(api -X POST -H 'Content-Type: application/json' -d "$body" "$url/v1/sessions" | field "['id']")
while [[ "$(api "$url/v1/sessions/$session" | field "['state']")" == running ]]; do sleep 0.5; done
api "$url/v1/sessions/$session" | python3 -c "import json,sys; s=json.load(sys.stdin)
print(f\"   session {s['id']}: {s['state']}, {s['frames']} frames, {s['changes']} changes\")
if s['state'] != 'finished': sys.exit('session did not finish: ' + s.get('error', ''))"

# 4. Frames across the timeline, and a slice at its end.
echo "== 4. frames and a slice into $out"
timeline=$(api "$url/v1/timeline?limit=10000")
times=$(echo "$timeline" | python3 -c "import json,sys; ev=json.load(sys.stdin)['events']
if not ev: sys.exit('the session put no change on the timeline')
t0, t1 = ev[0]['t'], ev[-1]['t']
# A millisecond past the last event: t in float seconds carries about 0.2 us, which can fall
# just before the event's own nanosecond.
print(t0 - 1, *(t0 + (t1 - t0) * k / 3 for k in (1, 2)), t1 + 1e-3)")
echo "$timeline" | python3 -c "import json,sys; ev=json.load(sys.stdin)['events']
print(f'   timeline: {len(ev)} events over {ev[-1][\"t\"] - ev[0][\"t\"]:.2f} s')"
k=0
for t in $times; do
  file="$out/frame-$k.png"
  api -D "$out/frame-$k.headers" -o "$file" \
    "$url/v1/frames?t=$t&camera=main&width=640&height=360&spp=16"
  echo "   $file: t=$t, version $(grep -i '^x-tilf-version' "$out/frame-$k.headers" | tr -d '\r' | cut -d' ' -f2)"
  k=$((k + 1))
done
api -o "$out/slice.png" "$url/v1/ilf/slice?at=0,1.0,0&res=256x128&exposure=1"
echo "   $out/slice.png: the ILF at the timeline's end, at the centre of the capture region"
api "$url/v1/metrics" | grep -E "^tilf_(dcp_runs_total|dcp_coalesced_changes_total|timeline_events|frames_rendered_total)" | sed 's/^/   /'

cat <<EOF
main job done: $out/{frame-0..3.png,slice.png,serve.log}, inputs in $cache
the service is still running at $url/v1 (pid $(cat "$out/serve.pid")), e.g.
  curl $url/v1/lights
  curl -o frame.png '$url/v1/frames?camera=main&width=640&height=360&spp=4'
stop it with: kill \$(cat $out/serve.pid)
open the viewer (frames refined live, the timeline, the lights' editor): $url/
EOF
