#!/usr/bin/env bash
# Turn the verified upstream source into this project's LIGGGHTS tree.
#
# Usage:
#   prepare.sh unpack CACHE_DIR TREE_DIR   unpack (or copy $LIGGGHTS_SOURCE when it is
#                                          a directory) into TREE_DIR and apply
#                                          patches/*.patch in order
#   prepare.sh link FIX_DIR TREE_DIR       link the fix sources of FIX_DIR into
#                                          TREE_DIR/src, so LIGGGHTS's own style
#                                          generation (Make.sh style) registers them
set -euo pipefail

readonly TARBALL=liggghts_3.8.0+repack1.orig.tar.xz
readonly TOP=LIGGGHTS-PUBLIC-3.8.0
here=$(cd "$(dirname "$0")" && pwd)

die() { echo "prepare.sh: error: $*" >&2; exit 1; }

unpack() {
  local cache=$1 tree=$2 tmp
  tmp="$tree.tmp"
  rm -rf "$tmp" && mkdir -p "$tmp"
  if [ -n "${LIGGGHTS_SOURCE:-}" ] && [ -d "$LIGGGHTS_SOURCE" ]; then
    [ -f "$LIGGGHTS_SOURCE/src/version_liggghts.txt" ] \
      || die "LIGGGHTS_SOURCE=$LIGGGHTS_SOURCE has no src/version_liggghts.txt: not a LIGGGHTS tree"
    grep -q '3\.8\.0' "$LIGGGHTS_SOURCE/src/version_liggghts.txt" \
      || die "LIGGGHTS_SOURCE=$LIGGGHTS_SOURCE is LIGGGHTS $(cat "$LIGGGHTS_SOURCE/src/version_liggghts.txt"), expected 3.8.0"
    cp -a "$LIGGGHTS_SOURCE/." "$tmp/"
  else
    [ -f "$cache/$TARBALL" ] || die "$cache/$TARBALL is missing: run fetch.sh first"
    tar -xJf "$cache/$TARBALL" -C "$tmp"
    [ -d "$tmp/$TOP" ] || die "$TARBALL does not hold $TOP/"
    shopt -s dotglob && mv "$tmp/$TOP"/* "$tmp/" && rmdir "$tmp/$TOP"
  fi
  local p
  for p in "$here"/patches/*.patch; do
    patch -d "$tmp" -p1 --batch --forward --quiet < "$p" \
      || die "patch $(basename "$p") does not apply to the LIGGGHTS source"
  done
  rm -rf "$tree" && mv "$tmp" "$tree"
  echo "prepare.sh: patched LIGGGHTS tree ready in $tree ($(ls "$here"/patches/*.patch | wc -l) patches)"
}

# Sources of the fix that LIGGGHTS compiles: the pure column solver and the glue.
# The C API (rans_column_capi.*) is for Python only and stays out.
link() {
  local fixdir tree=$2 f
  fixdir=$(cd "$1" && pwd)
  [ -d "$tree/src" ] || die "$tree/src does not exist: run prepare.sh unpack first"
  for f in "$fixdir"/*.h "$fixdir"/*.cpp; do
    case "$(basename "$f")" in *capi*) continue ;; esac
    ln -sfn "$f" "$tree/src/$(basename "$f")"
  done
  # drop links left by fix sources that were removed or renamed
  find "$tree/src" -maxdepth 1 -xtype l -delete
}

case "${1:-}" in
  unpack) [ $# -eq 3 ] || die "usage: prepare.sh unpack CACHE_DIR TREE_DIR"; unpack "$2" "$3" ;;
  link)   [ $# -eq 3 ] || die "usage: prepare.sh link FIX_DIR TREE_DIR"; link "$2" "$3" ;;
  *) die "usage: prepare.sh unpack CACHE_DIR TREE_DIR | link FIX_DIR TREE_DIR" ;;
esac
