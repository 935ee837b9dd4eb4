#!/usr/bin/env bash
# Check the system tools the build needs; install the missing ones with apt-get
# when running as root, otherwise (or with SEDTRANS_NO_INSTALL set) name them and stop.
set -euo pipefail

# tool -> Debian package that provides it
declare -A PKG=(
  [mpicxx]=libopenmpi-dev [mpicc]=libopenmpi-dev [mpirun]=openmpi-bin
  [cmake]=cmake [ninja]=ninja-build [g++]=g++ [gcc]=gcc [make]=make
  [xz]=xz-utils [patch]=patch [sha256sum]=coreutils [python3]=python3
)

missing=()
for tool in "${!PKG[@]}"; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if command -v python3 >/dev/null 2>&1 && ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  missing+=("python3-venv")
  PKG[python3-venv]=python3-venv
fi

[ ${#missing[@]} -eq 0 ] && exit 0

pkgs=$(for t in "${missing[@]}"; do echo "${PKG[$t]}"; done | sort -u | tr '\n' ' ')
echo "sysdeps.sh: missing tools: ${missing[*]} (Debian packages: $pkgs)"
if [ "$(id -u)" -ne 0 ] || [ -n "${SEDTRANS_NO_INSTALL:-}" ]; then
  echo "sysdeps.sh: error: not root, cannot install them; run: sudo apt-get install -y $pkgs" >&2
  exit 1
fi
command -v apt-get >/dev/null || { echo "sysdeps.sh: error: apt-get not found; install: ${missing[*]}" >&2; exit 1; }
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
# shellcheck disable=SC2086
apt-get install -y -q --no-install-recommends $pkgs
still=()
for tool in "${missing[@]}"; do
  [ "$tool" = python3-venv ] && { python3 -c 'import venv, ensurepip' 2>/dev/null || still+=("$tool"); continue; }
  command -v "$tool" >/dev/null 2>&1 || still+=("$tool")
done
if [ ${#still[@]} -gt 0 ]; then
  echo "sysdeps.sh: error: still missing after apt-get install: ${still[*]}" >&2
  exit 1
fi
echo "sysdeps.sh: installed $pkgs"
