#!/usr/bin/env bash
# Shows that a refactor keeps outputs byte-identical: runs every shipped case (or the case files
# given) with two microgrid binaries and compares waveforms.csv, summary.json (without its
# wall-time lines: wall_s, realtime_factor) and any COMTRADE files byte for byte.
#   scripts/compare_outputs.sh OLD_BIN NEW_BIN [CASE.pbtxt ...] [-- --set PATH=VALUE ...]
# Build the old binary from a worktree, e.g.
#   git worktree add /tmp/base <rev> && cmake -S /tmp/base -B /tmp/base/build && \
#     cmake --build /tmp/base/build --target microgrid
# Prints one line per case; exits 1 if any output differs (or a run's exit code does).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ]; then
  echo "usage: scripts/compare_outputs.sh OLD_BIN NEW_BIN [CASE.pbtxt ...] [-- --set PATH=VALUE ...]" >&2
  exit 2
fi
old_bin=$(realpath "$1")
new_bin=$(realpath "$2")
shift 2
cases=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do cases+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
extra=("$@")
if [ ${#cases[@]} -eq 0 ]; then
  cases=(cases/default.pbtxt cases/network_demo.pbtxt)
  for f in cases/paper/*.pbtxt cases/microgrid/*.pbtxt; do
    case "$f" in *_sweep.pbtxt) ;; *) cases+=("$f") ;; esac
  done
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
status=0
for c in "${cases[@]}"; do
  name=$(basename "$c" .pbtxt)
  codes=()
  for side in old new; do
    bin=$old_bin
    [ $side = new ] && bin=$new_bin
    set +e
    "$bin" run "$c" --out "$work/$side/$name" --quiet "${extra[@]}" 2>"$work/$side.$name.err"
    codes+=($?)
    set -e
    # wall-time fields differ from run to run
    if [ -f "$work/$side/$name/summary.json" ]; then
      grep -v -E '"(wall_s|realtime_factor)":' "$work/$side/$name/summary.json" \
        >"$work/$side/$name/summary.cmp" || true
    fi
  done
  same=yes
  [ "${codes[0]}" = "${codes[1]}" ] || same="no (exit ${codes[0]} vs ${codes[1]})"
  if [ "$same" = yes ]; then
    for f in $(cd "$work/old/$name" 2>/dev/null && find . -type f ! -name summary.json | sort); do
      if ! cmp -s "$work/old/$name/$f" "$work/new/$name/$f"; then same="no ($f differs)"; break; fi
    done
    [ -d "$work/new/$name" ] && [ -d "$work/old/$name" ] || same="no (no outputs)"
  fi
  printf '%-28s exit %s  identical: %s\n' "$name" "${codes[1]}" "$same"
  [ "$same" = yes ] || status=1
done
exit $status
