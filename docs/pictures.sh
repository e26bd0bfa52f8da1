#!/usr/bin/env bash
# Regenerate the README's pictures from one run of the built-in example (they are the
# report's own pictures): bash docs/pictures.sh [SFS_CAM]
set -euo pipefail
cd "$(dirname "$0")"
here=$(pwd)
sfs=${1:-$( [ -x "$here/../.venv/bin/sfs-cam" ] && echo "$here/../.venv/bin/sfs-cam" || echo sfs-cam )}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$sfs" run --example bridge --time 5 -o "$out/bridge" >/dev/null
cp "$out/bridge/design/view-0.png" bridge-surface.png
cp "$out/bridge/design/labyrinths.png" bridge-labyrinths.png
cp "$out/bridge/unfold/overview.png" bridge-parts.png
cp "$out/bridge/nest/sheet-01.png" bridge-sheet.png
cp "$out/bridge/unfold/folded-2.png" bridge-folded.png
