#!/usr/bin/env bash
# Yade, the peer of the benchmark: Debian's package `yade`, which ships the
# HydroForceEngine example that tools/peer.py times.  Only `make bench` needs it,
# never the build or the tests.
#
#   tools/install_yade.sh       check; install with apt-get when root, otherwise name what is missing
#
# With SEDTRANS_NO_INSTALL set it only checks.  Exit status 0 when `yade` runs.
set -euo pipefail

# The version the measurement used (Debian 12); another one is used but named.
WANTED=2023.02a

have_yade() { command -v yade >/dev/null 2>&1; }

if ! have_yade; then
  echo "install_yade.sh: missing tool: yade (Debian package: yade)"
  if [ "$(id -u)" -ne 0 ] || [ -n "${SEDTRANS_NO_INSTALL:-}" ]; then
    echo "install_yade.sh: error: not installing; run: sudo apt-get install -y --no-install-recommends yade" >&2
    exit 1
  fi
  command -v apt-get >/dev/null || { echo "install_yade.sh: error: apt-get not found; install Yade $WANTED" >&2; exit 1; }
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  # without recommends: the headless run needs neither the Qt viewer's extras nor the docs' HTML
  apt-get install -y -q --no-install-recommends yade
  have_yade || { echo "install_yade.sh: error: still missing after apt-get install: yade" >&2; exit 1; }
  echo "install_yade.sh: installed yade"
fi

version=$(dpkg-query -W -f='${Version}' yade 2>/dev/null || echo unknown)
case "$version" in
  "$WANTED"*) ;;
  *) echo "install_yade.sh: note: yade $version, the issue measured $WANTED" >&2 ;;
esac
