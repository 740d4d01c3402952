#!/usr/bin/env bash
# The goldens of every shipped case, sweep and decoupling study (tests/data/goldens/) and the doc
# tables made from them (docs/tables/*.table into docs/*.md).
#   scripts/goldens.sh                   build, then run the golden tests
#   scripts/goldens.sh --update [NAME..] rerun the manifest's lines (all, or those named), rewrite
#                                        their goldens, then the doc tables: after a change that
#                                        moves results on purpose; read the diff before committing
#   scripts/goldens.sh --tables          rewrite the doc tables from the committed goldens (after
#                                        editing a template in docs/tables/)
set -euo pipefail
cd "$(dirname "$0")/.."
tool() {
  [ -f build/CMakeCache.txt ] || cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build -j"$(nproc)" --target golden_tool microgrid >/dev/null
  build/bin/golden_tool "$@"
}
case "${1:-}" in
  --update) shift; tool update "$@"; tool tables ;;
  --tables) tool tables ;;
  "")
    scripts/build.sh
    ctest --test-dir build -R '^(GoldenRun/|Goldens\.|Golden[A-Z][a-z]*\.)' --output-on-failure \
      -j"$(nproc)" ;;
  *) echo "usage: scripts/goldens.sh [--update [NAME...] | --tables]" >&2; exit 2 ;;
esac
