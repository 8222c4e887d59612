#!/usr/bin/env bash
# Build the prototype against Debian's oneDNN (apt-get install libdnnl-dev: oneDNN 2.6, OpenMP) and the XLA FFI
# headers jax ships. Writes libjaxplan_conv.so beside this script.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python="${PYTHON:-python}"
include="$("$python" -c 'import jax.ffi; print(jax.ffi.include_dir())')"
g++ -O3 -march=native -std=c++17 -shared -fPIC -I"$include" "$here/conv.cc" -o "$here/libjaxplan_conv.so" -ldnnl
