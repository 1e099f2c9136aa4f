#!/bin/sh
# Install a libLLVM that drjit's LLVM backend can use: Debian's libllvm19 where
# this is root with apt; otherwise print the command and fail.
set -e
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing libllvm19 for drjit (Debian 12's LLVM 14/15 abort renders)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
else
    echo "mitsuba-phong: drjit needs LLVM 19: run 'sudo apt-get install libllvm19'" \
         "(Debian 12/13), or set DRJIT_LIBLLVM_PATH to a libLLVM 17..22" >&2
    exit 1
fi
