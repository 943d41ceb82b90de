#!/usr/bin/env bash
# Builds CVODE from Debian's own SUNDIALS source package with -O2 (CMake's Release build)
# into target/sundials-release/, once (later runs find it there), for
# `cargo bench --bench rust_modules`, which compiles benches/c/fitted_flux.c against it and
# against Debian's library (benches/common/mod.rs).
#
# The source comes through apt-get from the Debian archive this machine already uses: a
# private apt configuration under target/apt/ adds deb-src entries copied from the system's
# deb entries, so the system's apt configuration is left untouched.
set -euo pipefail

root="$(cd "$(dirname "$0")/../.." && pwd)"
prefix="$root/target/sundials-release"
work="$root/target/sundials-src"

if [[ -f "$prefix/lib/libsundials_cvode.so" ]]; then
    echo "$prefix already built"
    exit 0
fi

apt_dir="$root/target/apt"
mkdir -p "$apt_dir/sources.list.d" "$apt_dir/lists/partial" "$work"
found=0
for f in /etc/apt/sources.list.d/*.sources; do
    [[ -f "$f" ]] && grep -q '^Types: deb$' "$f" || continue
    sed 's/^Types: deb$/Types: deb-src/' "$f" > "$apt_dir/sources.list.d/$(basename "$f")"
    found=1
done
if [[ -f /etc/apt/sources.list ]] && grep -q '^deb ' /etc/apt/sources.list; then
    sed -n 's/^deb /deb-src /p' /etc/apt/sources.list > "$apt_dir/sources.list.d/system.list"
    found=1
fi
if [[ $found == 0 ]]; then
    echo "no Debian archive configured in /etc/apt: cannot fetch the sundials source package" >&2
    exit 1
fi
apt_opts=(-o "Dir::Etc::SourceList=/dev/null" -o "Dir::Etc::SourceParts=$apt_dir/sources.list.d"
          -o "Dir::State::Lists=$apt_dir/lists")
apt-get "${apt_opts[@]}" update -qq
version="$(dpkg-query -W -f='${source:Version}' libsundials-dev)"
(cd "$work" && apt-get "${apt_opts[@]}" source --download-only "sundials=$version")
dsc="$(ls "$work"/sundials_*.dsc | head -1)"
rm -rf "$work/src"
dpkg-source --no-check -x "$dsc" "$work/src" > /dev/null

cmake -S "$work/src" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX="$prefix" \
    -DBUILD_CVODE=ON -DBUILD_ARKODE=OFF -DBUILD_CVODES=OFF -DBUILD_IDA=OFF -DBUILD_IDAS=OFF \
    -DBUILD_KINSOL=OFF -DBUILD_STATIC_LIBS=OFF -DEXAMPLES_ENABLE_C=OFF -DEXAMPLES_INSTALL=OFF > /dev/null
cmake --build "$work/build" -j "$(nproc)" > /dev/null
cmake --install "$work/build" > /dev/null
echo "built CVODE $version at -O2 into $prefix"
