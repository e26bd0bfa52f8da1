#!/usr/bin/env bash
# Regenerate the README's pictures from one run of the built-in example (they are the
# report's own pictures): bash docs/pictures.sh [SFS_CAM]
set -euo pipefail
cd "$(dirname "$0")"
here=$(pwd)
sfs=${1:-$( [ -x "$here/../.venv/bin/sfs-cam" ] && echo "$here/../.venv/bin/sfs-cam" || echo sfs-cam )}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$sfs" run --time 5 -o "$out/piece" >/dev/null
cp "$out/piece/design/view-0.png" piece-surface.png
cp "$out/piece/design/labyrinths.png" piece-labyrinths.png
cp "$out/piece/unfold/overview.png" piece-parts.png
cp "$out/piece/nest/sheet-01.png" piece-sheet.png
cp "$out/piece/unfold/folded-2.png" piece-folded.png
