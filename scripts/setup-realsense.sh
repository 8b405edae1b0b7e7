#!/usr/bin/env bash
# Prepare librealsense2 2.56.5 for the `realsense` cargo feature (realsense-sys 2.56.5), from the
# pyrealsense2 wheel on PyPI: its Python extension contains librealsense2 statically and exports
# the rs2_* C API. Needs python3 with pip, and patchelf; at run time libpython3.11, libusb-1.0-0
# and libudev1. Writes third_party/realsense/ (ignored by git), which .cargo/config.toml's
# PKG_CONFIG_PATH and build.rs's rpath point at.
set -euo pipefail
WHEEL_VER=2.56.5.9235   # must match the realsense-sys bindings (2.56.5)
DEST=$(realpath -m "${1:-$(dirname "$0")/../third_party/realsense}")
if [ -f "$DEST/lib/pkgconfig/realsense2.pc" ]; then
  echo "librealsense2 already prepared in $DEST/lib"
  exit 0
fi
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
python3 -m pip download --quiet --disable-pip-version-check --no-deps --only-binary=:all: --python-version 3.11 \
    --platform manylinux1_x86_64 -d "$tmp" "pyrealsense2==$WHEEL_VER"
python3 -m zipfile -e "$tmp"/pyrealsense2-*.whl "$tmp/x"
mkdir -p "$DEST/lib/pkgconfig"
so="$DEST/lib/librealsense2.so.2.56.5"
cp "$tmp/x/pyrealsense2/pyrealsense2.cpython-311-x86_64-linux-gnu.so" "$so"
patchelf --set-soname librealsense2.so.2.56 "$so"      # separate calls: patchelf 0.14 garbles
patchelf --add-needed libpython3.11.so.1.0 "$so"       # the SONAME when both are combined
ln -sf librealsense2.so.2.56.5 "$DEST/lib/librealsense2.so.2.56"
ln -sf librealsense2.so.2.56 "$DEST/lib/librealsense2.so"
cat > "$DEST/lib/pkgconfig/realsense2.pc" <<'PC'
prefix=${pcfiledir}/../..
libdir=${prefix}/lib

Name: realsense2
Description: librealsense2 2.56.5 (from the pyrealsense2 2.56.5.9235 wheel)
Version: 2.56.5
Libs: -L${libdir} -lrealsense2
Cflags:
PC
echo "librealsense2 ready in $DEST/lib"
