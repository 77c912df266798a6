#!/usr/bin/env bash
# Installs the Debian 12 packages bayesmesh needs to build and test, if they are missing.
# With --fuzz also clang and its runtimes (libFuzzer), for -DBAYESMESH_FUZZ=ON: some 250 MB, so only when asked.
set -euo pipefail
packages=(cmake g++ make libpcl-dev libeigen3-dev libflann-dev libboost-dev libvtk9-dev libgtest-dev
          libomp-dev)
for arg in "$@"; do
  case "$arg" in
    --fuzz) packages+=(clang libclang-rt-14-dev) ;;
    *) echo "usage: $0 [--fuzz]" >&2; exit 1 ;;
  esac
done
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
