#!/usr/bin/env bash
# Re-split the Warp library (.wA/.wB, from ../shared/device/fetch-warp) so that each of the two device
# calls fits the 64 MiB a call may carry beside the working tree, which grows with the repository:
#   call A carries the tree + .wA;  call B carries the tree + .wB + .whl (+ .commit, .in/ when resuming).
# Usage, from the repo root, before the first device call:  bash scripts/fit_warp_parts.sh
# (MARGIN_KB=N: room kept free in each call, 1 MiB by default; more when .in/ will be carried)
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
[ -f .wB/warp_slim.tar.xz ] && ls .wA/warp.so.xz.part* >/dev/null 2>&1 || { echo "no .wA/.wB here: run ../shared/device/fetch-warp first" >&2; exit 1; }
limit=$((64 * 1024 * 1024))
# the viewer's wheels (mujoco-studio, pyopengl: 12 MB) are not needed headless; mujoco imports without them
mkdir -p .whl-viewer
for w in .whl/mujoco_studio-*.whl .whl/pyopengl-*.whl; do [ -f "$w" ] && mv "$w" .whl-viewer/; done
margin=$((${MARGIN_KB:-1024} * 1024))  # .commit, a small .in/, files written before the call, the transfer's own overhead
tree=$( (git ls-files -z; git ls-files -z --others --exclude-standard) | xargs -0 stat -c %s 2>/dev/null | awk '{s += $1} END {print s + 0}')
whl=$(du -sb .whl 2>/dev/null | cut -f1); whl=${whl:-0}
slim=$(stat -c %s .wB/warp_slim.tar.xz)
tmp=$(mktemp); trap 'rm -f "$tmp"' EXIT
cat .wA/warp.so.xz.part* .wB/warp.so.xz.part* > "$tmp"
xz -t "$tmp"  # the parts must join into one whole archive
total=$(stat -c %s "$tmp")
first=$((limit - margin - tree))                      # the most call A can take
least=$((total - (limit - margin - tree - whl - slim)))  # the least call A must take so that call B fits
if [ "$first" -lt "$least" ]; then
  echo "cannot fit: tree $tree B, .whl $whl B, warp $total B need two calls of more than 64 MiB" >&2; exit 1
fi
part=$(((first + least) / 2))  # the same slack in both calls
rm -f .wA/warp.so.xz.part* .wB/warp.so.xz.part*
head -c "$part" "$tmp" > .wA/warp.so.xz.partaa
tail -c +"$((part + 1))" "$tmp" > .wB/warp.so.xz.partab
echo "call A: $((tree + part)) B, call B: $((tree + total - part + slim + whl)) B (limit $limit B)"
