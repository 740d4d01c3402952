#!/usr/bin/env bash
# clang-tidy (clang-tidy 14 as Debian 12 ships it) on the project's sources: every compile unit of
# build/compile_commands.json under core network inverters sync cases app tests bench fuzz, with
# the root .clang-tidy (cases/.clang-tidy and app/.clang-tidy add the function-size limit) and
# the project's own headers. Configures build/ if it has no compile commands and generates the
# Protobuf headers the sources include; the rest of the build is not needed.
# Prints each warning once and exits 1 if there is any.
#   scripts/tidy.sh [-j N] [FILE.cpp ...]     (default: 2 files at a time, every compile unit)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=2
while [ $# -gt 0 ]; do
  case "$1" in
    -j) jobs="$2"; shift 2 ;;
    -j*) jobs="${1#-j}"; shift ;;
    -*) echo "usage: scripts/tidy.sh [-j N] [FILE.cpp ...]" >&2; exit 2 ;;
    *) break ;;
  esac
done
tool=$(command -v clang-tidy-14 || command -v clang-tidy || true)
if [ -z "$tool" ]; then
  echo "tidy.sh: clang-tidy not found (scripts/setup.sh installs it)" >&2
  exit 2
fi
if [ ! -f build/compile_commands.json ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build build --target mg_cases_proto >/dev/null
folders='core|network|inverters|sync|cases|app|tests|bench|fuzz'
if [ $# -gt 0 ]; then
  mapfile -t files < <(realpath "$@")
else
  mapfile -t files < <(sed -n 's/^ *"file": "\(.*\)",\{0,1\}$/\1/p' build/compile_commands.json |
                         grep -E "^$root/($folders)/" | sort -u)
fi
log=$(mktemp)
trap 'rm -f "$log" "$log.clean"' EXIT
start=$(date +%s)
# clang-tidy exits non-zero on an error (a file that does not compile); warnings are counted below.
set +e
printf '%s\0' "${files[@]}" |
  xargs -0 -n 1 -P "$jobs" "$tool" -p build --quiet --header-filter="^$root/($folders)/" \
    >"$log" 2>&1
status=$?
set -e
# Each warning once (a header's is reported by every unit that includes it, as layer/../core/x.h
# from another layer), with its context; paths relative to the repository.
sed -E -e ':a' -e 's#/[^/.][^/]*/\.\./#/#' -e 'ta' -e "s#^$root/##" "$log" |
  grep -v -E '^[0-9]+ (warning|error)s? (and [0-9]+ (warning|error)s? )?generated\.$' \
  >"$log.clean" || true
warnings=$(grep -E '^[^ ].*:[0-9]+:[0-9]+: (warning|error):' "$log.clean" | sort -u || true)
awk '/^[^ ].*:[0-9]+:[0-9]+: (warning|error):/ { skip = seen[$0]++ > 0 } !skip' "$log.clean"
count=$(printf '%s' "$warnings" | grep -c . || true)
echo "tidy.sh: ${#files[@]} files, $count warnings, $(( $(date +%s) - start )) s" >&2
if [ "$count" -gt 0 ] || [ "$status" -ne 0 ]; then
  exit 1
fi
