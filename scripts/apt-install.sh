#!/bin/sh
# apt-install.sh "PACKAGE..." WHY: install Debian packages the set-up needs, where
# this is root with apt; otherwise print the command to run and fail.
set -e
package=$1
why=$2
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing $package: $why"
    apt-get update -qq
    # shellcheck disable=SC2086 # several packages, split on spaces
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $package >/dev/null
else
    echo "mitsuba-phong: $why; run 'sudo apt-get install $package' (Debian/Ubuntu)" >&2
    exit 1
fi
