#!/bin/sh
# Builds scripts/loop-cpu.c against this tree's build (make first) into
# build/loop-cpu.  See loop-cpu.c for what it measures.
set -eu
cd "$(dirname "$0")/.."
B=${BUILD:-build/release}
cc -O2 -g -std=c11 -Wall -Wextra -Werror -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE \
  -Icommon/base -Icommon/data -Icommon/render -Icommon/cluster -Icoordinator \
  $(pkg-config --cflags libuv) -o build/loop-cpu scripts/loop-cpu.c "$B/libcoordinator.a" "$B/libshearwarp.a" \
  $(pkg-config --libs libuv zlib libsodium libwebsockets libturbojpeg) -lm -pthread \
  -lgdcmMSFF -lgdcmDSED -lgdcmDICT -lgdcmIOD -lgdcmCommon -lnifti2 -lznz -lstdc++
