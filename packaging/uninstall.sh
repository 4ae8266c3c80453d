#!/bin/sh
# `make uninstall`: removes the files `cmake --install BUILD_DIR` puts in place, learnt by
# installing into a scratch directory (install_manifest.txt may describe another DESTDIR),
# except the configuration and token in /etc/regait and the archive in /var/lib/regait.
set -eu
build_dir=${1:-build}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
DESTDIR="$scratch" cmake --install "$build_dir" >/dev/null
config_dir=$(sed -n 's/^REGAIT_CONFIG_DIR:PATH=//p' "$build_dir/CMakeCache.txt")
(cd "$scratch" && find . ! -type d) | sed 's|^\.||' | while read -r file; do
  case "$file" in "${config_dir:-/etc/regait}"/*) continue ;; esac
  rm -fv "${DESTDIR:-}$file"
done
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build_dir/CMakeCache.txt")
for dir in "$prefix/share/regait/gaits" "$prefix/share/regait/genomes" "$prefix/share/regait/models" \
           "$prefix/share/regait" "$prefix/share/doc/regait"; do
  rmdir "${DESTDIR:-}$dir" 2>/dev/null || true
done
echo "regait: kept ${config_dir:-/etc/regait} (configuration, API token) and /var/lib/regait (archive);" \
     "the system user regait stays (userdel regait to remove it)"
