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
# every part, in the order of their names (aa, ab, ...), whichever folder holds it
for f in .wA*/warp.so.xz.part* .wB/warp.so.xz.part*; do if [ -f "$f" ]; then echo "${f##*.part} $f"; fi; done | sort |
  cut -d' ' -f2 | xargs cat > "$tmp"
xz -t "$tmp"  # the parts must join into one whole archive
total=$(stat -c %s "$tmp")
first=$((limit - margin - tree))                      # the most one A call can take
bmax=$((limit - margin - tree - whl - slim))          # the most call B can take beside the wheels
[ "$bmax" -gt 0 ] && [ "$first" -gt 0 ] || { echo "cannot fit: tree $tree B and .whl $whl B leave no room" >&2; exit 1; }
# as few A calls as fit (.wA, .wA2, ...: each its own call, `warpA` mode), the rest in call B, the A parts equal
nA=$(( (total - bmax + first - 1) / first )); [ "$nA" -ge 1 ] || nA=1
part=$(( (total - bmax + nA - 1) / nA )); [ "$part" -le "$first" ] || part=$first
rm -rf .wA .wA[0-9]*; rm -f .wB/warp.so.xz.part*
names=(aa ab ac ad ae af)
for i in $(seq 0 $((nA - 1))); do
  d=.wA; [ "$i" -gt 0 ] && d=.wA$((i + 1))
  mkdir -p "$d"; grep -qx "/$d/" .git/info/exclude 2>/dev/null || echo "/$d/" >> .git/info/exclude
  dd if="$tmp" of="$d/warp.so.xz.part${names[$i]}" bs=1M iflag=skip_bytes,count_bytes skip=$((i * part)) \
    count="$part" status=none
done
dd if="$tmp" of=".wB/warp.so.xz.part${names[$nA]}" bs=1M iflag=skip_bytes skip=$((nA * part)) status=none
echo "$nA A call(s) of $((tree + part)) B (.wA$( [ "$nA" -gt 1 ] && echo " .. .wA$nA")), call B: $((tree + total - nA * part + slim + whl)) B (limit $limit B)"
