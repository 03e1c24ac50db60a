#!/usr/bin/env bash
# The .deb, unpacked into a temporary root (dpkg-deb -x), runs from there on its own: the
# installed rigd serves the page, uPlot and openapi.json from the installed data dir (never
# the source tree: a marker written into the installed page comes back) and runs the demo
# sweep on the simulated bench from the installed examples with the installed rig-sim. The
# service files (unit, udev rules, man pages, completion) must be in it; their contents are
# checked by test_service_files.sh.
# Usage: test_install.sh BUILD_DIR
set -euo pipefail
build=$1
tmp=$(mktemp -d /tmp/batrig-install.XXXXXX)
pid=
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; [ -f "$tmp/rigd.log" ] && tail -20 "$tmp/rigd.log"; exit 1; }
# A command that fails under set -e names itself instead of ending the test without a word.
trap 'echo "FAIL: line $LINENO: \"$BASH_COMMAND\" exited $?" >&2' ERR

(cd "$build" && cpack -G DEB -B "$tmp/pkg" >"$tmp/cpack.log" 2>&1) || { cat "$tmp/cpack.log"; fail "cpack"; }
deb=$(ls "$tmp"/pkg/batrig_*.deb)
dpkg-deb -I "$deb" >"$tmp/info"
for dep in libserialport0 libsystemd0 libssl3 libcurl4 openssl; do
  grep -q "Depends: .*$dep" "$tmp/info" || fail "the package does not declare $dep"
done
dpkg-deb -x "$deb" "$tmp/root"
# Every shared library the installed programs load comes from a package the .deb depends on
# (readelf's NEEDED entries, found through dpkg -S; libc6's own libraries are always there).
depends=$(sed -n 's/^ Depends: //p' "$tmp/info")
for bin in "$tmp"/root/usr/bin/*; do
  for lib in $(readelf -d "$bin" | sed -n 's/.*Shared library: \[\(.*\)\]/\1/p'); do
    # awk reads to the end (an early exit could SIGPIPE ldconfig under pipefail); each lookup that
    # finds nothing is a named failure below, never a silent set -e exit.
    path=$(ldconfig -p 2>/dev/null | awk -v l="$lib" '$1 == l && !found { print $NF; found = 1 }' || true)
    [ -n "$path" ] || fail "$(basename "$bin") needs $lib, which ldconfig -p does not list"
    real=$(readlink -f "$path" || true)  # dpkg knows a file by the name its package ships (merged /usr: either)
    [ -n "$real" ] || fail "$(basename "$bin") needs $lib: ldconfig lists $path, which does not exist"
    pkg=$( { dpkg -S "$real" || dpkg -S "${real#/usr}" || dpkg -S "$path"; } 2>/dev/null | head -1 | cut -d: -f1 || true)
    [ -n "$pkg" ] || fail "$(basename "$bin") needs $lib from no package"
    case ", $depends," in *", $pkg"[\ ,]*) ;; *) fail "$(basename "$bin") needs $lib from $pkg, not in Depends: $depends" ;; esac
  done
done
dpkg-deb -e "$deb" "$tmp/control"
[ -x "$tmp/control/postinst" ] || fail "no postinst"
[ -x "$tmp/control/prerm" ] || fail "no prerm"
usr=$tmp/root/usr
for f in bin/rigd bin/rigctl bin/rig-sim share/batrig/openapi.json share/batrig/web/index.html \
         share/batrig/web/vendor/uplot/uPlot.iife.min.js share/batrig/examples/bench-sim.json \
         lib/systemd/system/rigd.service lib/udev/rules.d/60-batrig.rules share/man/man1/rigd.1 \
         share/man/man1/rigctl.1 share/bash-completion/completions/rigctl; do
  [ -e "$usr/$f" ] || fail "missing $f"
done
if find "$tmp/root" -path '*node_modules*' | grep -q .; then fail "node_modules in the package"; fi
marker="installed-page-$$"
echo "<!-- $marker -->" >>"$usr/share/batrig/web/index.html"

# The source and build trees hidden under empty mounts in a private mount namespace, where the
# kernel lets us make one (root, or a user namespace); else they stay and the marker above is
# what proves the page came from the install.
src=$(cd "$(dirname "$0")/../.." && pwd)
hidden() {
  if unshare -m --propagation private true 2>/dev/null; then
    unshare -m --propagation private sh -c \
      'mount -t tmpfs none "$1" && { [ ! -d "$2" ] || mount -t tmpfs none "$2"; } && shift 2 && exec "$@"' \
      sh "$src" "$build" "$@"
  else
    echo "note: no mount namespace here: the source tree stays visible" >&2
    "$@"
  fi
}
ex=$usr/share/batrig/examples
hidden "$usr/bin/rigd" --bench "$ex/bench-sim.json" --run "$ex/sweeps/demo.json" --db "$tmp/demo.sqlite" \
  --http 127.0.0.1:0 >"$tmp/rigd.log" 2>&1 &
pid=$!
# Blocks until rigd says where it listens (tail follows the log; grep stops at the line).
line=$(timeout 60 tail -n +1 -f "$tmp/rigd.log" | grep -m1 -o 'listening on http://127.0.0.1:[0-9]*' || true)
port=${line##*:}
[ -n "$port" ] || fail "rigd never listened"
get() {  # GET $1: the status line and body
  exec 3<>"/dev/tcp/127.0.0.1/$port"
  printf 'GET %s HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n' "$1" >&3
  cat <&3
  exec 3<&-
}
page=$(get /)
uplot=$(get /vendor/uplot/uPlot.iife.min.js)
openapi=$(get /api/v1/openapi.json)
grep -qF "$marker" <<<"$page" || fail "the page did not come from the installed data dir"
[[ $uplot == "HTTP/1.1 200"* ]] || fail "uPlot not served from the install"
grep -qF '"openapi"' <<<"$openapi" || fail "openapi.json not served from the install"
wait "$pid" || fail "the demo sweep exited $?"
pid=
grep -q "point 4/4" "$tmp/rigd.log" || fail "the demo did not run its 4 points"
grep -q "no mount namespace" "$tmp/rigd.log" || echo "(source and build trees were hidden)"
echo "ok: $(basename "$deb") installs into a bare root, serves its page and runs the demo"
