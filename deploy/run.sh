#!/usr/bin/env bash
# The README's run command: installs what is missing, builds, and runs the main job on the
# bundled simple-room: check the scene, capture its probes, build the static ILF, cut a slice
# of it, propagate a move of the spot into it (DCP) and slice that, render the room, and render
# the bundled objects lit by the ILF before and after the move.
# Results land in out/simple-room/.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/deploy/setup.sh"
"$root/deploy/build.sh" release
tilf="$root/build/release/server/tilf"
scene="$root/deploy/scenes/simple-room/scene.json"
out="$root/out/simple-room"
mkdir -p "$out"

"$tilf" version
"$tilf" scene check "$scene"
"$tilf" capture synth --scene "$scene" --grid 6x2x6 --res 64x32 --spp 64 --seed 1 --out "$out/probes"
"$tilf" ilf build --probes "$out/probes/probes.json" --scene "$scene" --out "$out/room.tilf"
"$tilf" ilf info "$out/room.tilf" | head -n 12
"$tilf" ilf slice "$out/room.tilf" --at 0,1.25,0 --res 256x128 --exposure 2 --out "$out/slice.png"
"$tilf" render ref --scene "$scene" --camera main --width 640 --height 360 --spp 16 --exposure 2 --out "$out/main.png"
echo '{"lights": [{"id": "spot", "position": [3, 5.5, 0], "color": [1, 0.6, 0.3]}]}' >"$out/moved.json"
"$tilf" dcp "$out/room.tilf" --state "$out/moved.json" --out "$out/room-moved.tilf"
"$tilf" ilf slice "$out/room-moved.tilf" --at 0,1.25,0 --res 256x128 --exposure 2 --out "$out/slice-moved.png"
objects="$root/deploy/scenes/simple-room/objects.json"
"$tilf" render ilf --ilf "$out/room.tilf" --objects "$objects" --camera main --width 640 --height 360 --spp 16 --exposure 2 --out "$out/objects.png"
"$tilf" render ilf --ilf "$out/room.tilf" --objects "$objects" --state "$out/moved.json" --camera main --width 640 --height 360 --spp 16 --exposure 2 --out "$out/objects-moved.png"
echo "main job done: $out/{room.tilf,slice.png,room-moved.tilf,slice-moved.png,main.png,objects.png,objects-moved.png}"
