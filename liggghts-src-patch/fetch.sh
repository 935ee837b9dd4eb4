#!/usr/bin/env bash
# Obtain the upstream LIGGGHTS-PUBLIC 3.8.0 source tarball and verify it.
#
# Usage: fetch.sh CACHE_DIR
#
# Leaves CACHE_DIR/liggghts_3.8.0+repack1.orig.tar.xz, checked against its
# sha256, or stops with a message saying what went wrong.  Sources, in order:
#   1. $LIGGGHTS_SOURCE, when it names a tarball (a user-supplied copy, for
#      offline or HPC installs); it is checked and copied into the cache.
#      (When it names an unpacked tree, there is nothing to fetch: prepare.sh
#      uses the tree directly.)
#   2. a verified copy already in CACHE_DIR (never downloaded twice);
#   3. Debian's source package `liggghts` (bookworm main), fetched with
#      `apt-get source --download-only` through a private sources list and
#      lists directory, so the system's apt configuration is left untouched.
#      The Debian-side debian.tar.xz is not served here, so apt's exit code is
#      ignored: only the tarball's checksum decides.
set -euo pipefail

readonly TARBALL=liggghts_3.8.0+repack1.orig.tar.xz
readonly SHA256=c18721d9a870c5170f03b91e4f1ffe13335c66ed1f0ff2c64ebd3be91c37867a
readonly DEBIAN_SRC="deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian bookworm main"

die() { echo "fetch.sh: error: $*" >&2; exit 1; }

[ $# -eq 1 ] || die "usage: fetch.sh CACHE_DIR"
cache=$1
mkdir -p "$cache"
cache=$(cd "$cache" && pwd)
target="$cache/$TARBALL"

sha_of() { sha256sum "$1" | cut -d' ' -f1; }

# verify FILE WHAT: stop with both checksums named when FILE is not the tarball.
verify() {
  local got
  got=$(sha_of "$1")
  if [ "$got" != "$SHA256" ]; then
    die "checksum mismatch for $2 ($1): got sha256 $got, expected $SHA256 (upstream LIGGGHTS-PUBLIC 3.8.0 as $TARBALL)"
  fi
}

if [ -n "${LIGGGHTS_SOURCE:-}" ]; then
  if [ -d "$LIGGGHTS_SOURCE" ]; then
    echo "fetch.sh: LIGGGHTS_SOURCE is an unpacked tree ($LIGGGHTS_SOURCE): nothing to fetch"
    exit 0
  fi
  [ -f "$LIGGGHTS_SOURCE" ] || die "LIGGGHTS_SOURCE=$LIGGGHTS_SOURCE is neither a file nor a directory"
  verify "$LIGGGHTS_SOURCE" "LIGGGHTS_SOURCE"
  if [ "$(readlink -f "$LIGGGHTS_SOURCE")" != "$target" ]; then
    cp "$LIGGGHTS_SOURCE" "$target.part" && mv "$target.part" "$target"
  fi
  echo "fetch.sh: using verified $LIGGGHTS_SOURCE"
  exit 0
fi

if [ -f "$target" ]; then
  if [ "$(sha_of "$target")" = "$SHA256" ]; then
    echo "fetch.sh: verified copy already present: $target"
    exit 0
  fi
  mv "$target" "$target.bad"
  echo "fetch.sh: cached $target failed its checksum; moved to $target.bad, fetching again" >&2
fi

command -v apt-get >/dev/null || die "apt-get not found: cannot download the source; download $TARBALL (sha256 $SHA256) yourself and set LIGGGHTS_SOURCE to its path"

work=$(mktemp -d "$cache/apt.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/lists/partial"
echo "$DEBIAN_SRC" > "$work/sources.list"
apt_opts=(-o "Dir::Etc::SourceList=$work/sources.list" -o "Dir::Etc::SourceParts=/dev/null"
          -o "Dir::State::Lists=$work/lists" -o "Debug::NoLocking=1")
echo "fetch.sh: downloading Debian source package liggghts (bookworm) ..."
apt-get "${apt_opts[@]}" update >"$work/update.log" 2>&1 \
  || { cat "$work/update.log" >&2; die "apt-get update on the private Debian bookworm deb-src list failed (log above)"; }
# apt fails on the missing debian.tar.xz after the orig tarball has arrived: ignore its status.
(cd "$work" && apt-get "${apt_opts[@]}" source --download-only liggghts >"$work/source.log" 2>&1) || true
if [ ! -f "$work/$TARBALL" ]; then
  cat "$work/source.log" >&2
  die "apt-get source did not deliver $TARBALL (log above)"
fi
verify "$work/$TARBALL" "the downloaded tarball"
mv "$work/$TARBALL" "$target"
echo "fetch.sh: downloaded and verified $target"
