#!/bin/sh
# Installs the Debian packages regait needs to build and test, only those missing.
# Used by `make run` and `make test`; safe to run again. systemd: systemd-analyze for
# tests/packaging (the unit check), systemd-sysusers for `make install`.
# `install-deps.sh fuzz` (make fuzz) also installs clang and libFuzzer's runtime, which
# only the fuzz targets need (fuzz/).
# The dashboard (web/dashboard/) is bundled with node and npm: Debian's nodejs and npm
# unless both commands are there already (a node from elsewhere, with its own npm, is
# kept); its tests (tests/dashboard/) drive Debian's chromium.
# Open MPI (libopenmpi-dev, openmpi-bin) is optional to the build (docs/cluster.md) and
# installed so that `make test` runs the tests over ranks (tests/cli/cluster_test.cpp).
set -eu
PACKAGES="g++ cmake ninja-build pkg-config libode-dev libeigen3-dev libboost-dev \
nlohmann-json3-dev libsqlite3-dev sqlite3 libgtest-dev libgmock-dev libbenchmark-dev \
systemd wrk curl chromium libopenmpi-dev openmpi-bin"
if [ "${1:-}" = fuzz ]; then
  PACKAGES="$PACKAGES clang libclang-rt-14-dev"
fi
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  PACKAGES="$PACKAGES nodejs npm"
fi

missing=""
for p in $PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0

echo "regait: installing missing Debian packages:$missing" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "regait: need root or sudo to install:$missing" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $missing
