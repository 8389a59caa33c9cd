#!/usr/bin/env bash
# Build CPython 3.13 from Debian 13's source package into PREFIX (for scripts/check_lerobot.sh, whose
# client, LeRobot 0.6.1, needs Python >= 3.12; tacsim's Debian 12 machines have 3.11 only and reach
# Debian's archive but not python.org). apt's state stays in a private folder: the system's sources
# and lists are not touched. Needs the usual build dependencies (libssl-dev, libffi-dev, zlib1g-dev,
# libbz2-dev, liblzma-dev, libsqlite3-dev, libreadline-dev, uuid-dev), present on those machines.
set -euo pipefail
PREFIX="${1:?usage: build_python_debian.sh PREFIX}"
VERSION=3.13.5-2+deb13u5    # trixie's (stable-security) python3.13 at the time of writing
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$WORK/lists/partial" "$WORK/cache/archives/partial"
echo "deb-src http://deb.debian.org/debian trixie main" > "$WORK/sources.list"
echo "deb-src http://deb.debian.org/debian-security trixie-security main" >> "$WORK/sources.list"
APT=(-o APT::Sandbox::User=root -o Dir::Etc::SourceList="$WORK/sources.list" -o Dir::Etc::SourceParts=/dev/null
     -o Dir::State::Lists="$WORK/lists" -o Dir::Cache="$WORK/cache")
apt-get "${APT[@]}" update -qq
(cd "$WORK" && apt-get "${APT[@]}" source --download-only -qq "python3.13=$VERSION")
tar -C "$WORK" -xf "$WORK"/python3.13_*.orig.tar.xz
cd "$WORK"/Python-3.13.*/
./configure --prefix="$PREFIX" --with-ensurepip=install > "$WORK/configure.log"
make -j"$(nproc)" > "$WORK/make.log" 2>&1 || { tail -30 "$WORK/make.log"; exit 1; }
make install > "$WORK/install.log" 2>&1 || { tail -30 "$WORK/install.log"; exit 1; }
"$PREFIX/bin/python3.13" -c 'import ssl, sqlite3, lzma, bz2, ctypes, zlib; import sys; print("built", sys.version)'
