#!/usr/bin/env bash
# clang-format (the root .clang-format, clang-format 14 as Debian 12 ships it) on the C++ sources:
# every .cpp and .h under core network inverters sync cases app python tests bench fuzz.
#   scripts/format.sh           formats them in place
#   scripts/format.sh --check   changes nothing: lists the files that are not formatted and exits 1
#                               if there is any (CI)
# Another clang-format version formats some lines differently: the script says so when it is
# not 14.
set -euo pipefail
cd "$(dirname "$0")/.."
check=no
case "${1:-}" in
  "") ;;
  --check) check=yes ;;
  *) echo "usage: scripts/format.sh [--check]" >&2; exit 2 ;;
esac
tool=$(command -v clang-format-14 || command -v clang-format || true)
if [ -z "$tool" ]; then
  echo "format.sh: clang-format not found (scripts/setup.sh installs it)" >&2
  exit 2
fi
version=$("$tool" --version | sed -n 's/.*version \([0-9]*\).*/\1/p')
[ "$version" = 14 ] || echo "format.sh: $tool is version $version, not 14: its output may differ" >&2
folders=(core network inverters sync cases app python tests bench fuzz)
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  # Tracked and new files (not ignored ones), so a build folder inside a layer is never touched.
  mapfile -t files < <(git ls-files --cached --others --exclude-standard -- "${folders[@]}" |
                         grep -E '\.(cpp|h)$' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
else
  mapfile -t files < <(find "${folders[@]}" -type f \( -name '*.cpp' -o -name '*.h' \) | sort)
fi
if [ "$check" = no ]; then
  printf '%s\0' "${files[@]}" | xargs -0 -n 16 -P 2 "$tool" -i --style=file
  exit 0
fi
# One line per file that clang-format would change.
unformatted=$(printf '%s\0' "${files[@]}" |
  xargs -0 -P 2 -I{} sh -c '"$1" --style=file "$2" | cmp -s - "$2" || echo "$2"' sh "$tool" {} |
  sort)
if [ -n "$unformatted" ]; then
  echo "$unformatted"
  echo "format.sh: $(echo "$unformatted" | wc -l) of ${#files[@]} files are not formatted" \
       "(scripts/format.sh formats them)" >&2
  exit 1
fi
echo "format.sh: ${#files[@]} files formatted"
