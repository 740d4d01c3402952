#!/usr/bin/env bash
# Installs the Debian 12 packages the project needs. Idempotent: installs only what is missing.
set -euo pipefail
# build-essential also brings gcc's sanitizer runtimes (libasan8, libubsan1, libtsan2, through
# libgcc-12-dev): scripts/sanitize.sh and scripts/tsan.sh need nothing more.
packages=(build-essential cmake libeigen3-dev libsuitesparse-dev libprotobuf-dev protobuf-compiler
          libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox
          nlohmann-json3-dev libcli11-dev  # summary.json (ordered_json), the CLI's options
          clang libclang-rt-14-dev         # clang: scripts/fuzz.sh (libFuzzer, ASan, UBSan)
          clang-format clang-tidy          # scripts/format.sh, scripts/tidy.sh
          python3 time                     # scripts/bench.sh: its JSON tables, peak RSS (GNU time)
          # The Python module (python/, docs/python.md) and its tests; pandas for
          # Result.to_pandas, matplotlib for docs/python.md's figure.
          pybind11-dev python3-dev python3-numpy python3-pytest python3-pandas python3-matplotlib)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
