#!/usr/bin/env bash
# The files that make rigd a service, checked without installing anything: the systemd unit
# (systemd-analyze verify, on a copy whose ExecStart is the build tree's rigd, since
# /usr/bin/rigd need not exist here; the man pages of its Documentation= are found in the
# source tree), both man pages (groff, warnings fatal), the bash completion (syntax and a few
# completions) and the udev rules (udevadm verify where systemd has it, else known keys and
# operators, and USB ids as udev writes them).
# Usage: test_service_files.sh SOURCE_DIR BUILD_DIR. Exit 77 (skipped) without systemd-analyze.
set -eu
src=$1
build=$2
pkg=$src/rig/package
command -v systemd-analyze >/dev/null || { echo "SKIP: no systemd-analyze"; exit 77; }
tmp=$(mktemp -d /tmp/batrig-service.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

# (a) The unit. Only the binary's path changes; the original must start /usr/bin/rigd.
unit=$pkg/rigd.service
grep -q '^ExecStart=/usr/bin/rigd ' "$unit" || fail "rigd.service: ExecStart is not /usr/bin/rigd"
[ -x "$build/bin/rigd" ] || fail "no $build/bin/rigd to stand in for /usr/bin/rigd"
mkdir -p "$tmp/unit" "$tmp/man/man1"
sed "s#^ExecStart=/usr/bin/rigd #ExecStart=$build/bin/rigd #" "$unit" >"$tmp/unit/rigd.service"
cp "$src/docs/man/rigd.1" "$src/docs/man/rigctl.1" "$tmp/man/man1/"
man_check=--man=yes
command -v man >/dev/null || man_check=--man=no
# --recursive-errors=no: a nonzero status for warnings about this unit, not about the targets
# it names (this machine's own units are not under test). Any line naming the unit fails too.
rc=0
out=$(cd "$tmp/unit" && MANPATH=$tmp/man systemd-analyze verify "$man_check" --recursive-errors=no \
  ./rigd.service 2>&1) || rc=$?
if [ "$rc" -ne 0 ] || grep -q 'rigd\.service' <<<"$out"; then
  printf '%s\n' "$out"
  fail "systemd-analyze verify rigd.service (exit $rc)"
fi

# (b) Man pages.
command -v groff >/dev/null || fail "no groff to check the man pages"
for page in "$src/docs/man/rigd.1" "$src/docs/man/rigctl.1"; do
  warnings=$(groff -man -Tutf8 -ww -z "$page" 2>&1)
  [ -z "$warnings" ] || { printf '%s\n' "$warnings"; fail "groff warns about $page"; }
done

# (c) Completion: syntax, then completions computed as readline would ask for them. RIGD_URL
# points at a closed port, so submit's question to rigd fails quietly.
completion=$pkg/rigctl.bash-completion
bash -n "$completion" || fail "bash -n $completion"
complete_words() {  # the completions of the command line "$@" (the last word being completed)
  PATH=$build/bin:$PATH RIGD_URL=http://127.0.0.1:9 bash --norc --noprofile -c '
    source "$1"; shift
    COMP_WORDS=("$@"); COMP_CWORD=$((${#COMP_WORDS[@]} - 1)); COMPREPLY=()
    _rigctl rigctl "${COMP_WORDS[COMP_CWORD]}" "${COMP_WORDS[COMP_CWORD - 1]}"
    echo "${COMPREPLY[*]}"' _ "$completion" "$@" 2>&1
}
got=$(complete_words rigctl exp)
[ "$got" = export ] || fail "completing 'rigctl exp' gave '$got', not 'export'"
got=$(complete_words rigctl export 1 --format '')
[ "$got" = "csv json rslog junit" ] || fail "completing 'rigctl export 1 --format ' gave '$got'"
got=$(complete_words rigctl runs --status f)
[ "$got" = finished ] || fail "completing 'rigctl runs --status f' gave '$got'"
got=$(cd "$pkg" && complete_words rigctl submit rigd.serv)
[ "$got" = rigd.service ] || fail "completing 'rigctl submit rigd.serv' (rigd down) gave '$got'"

# (d) udev rules.
rules=$pkg/60-batrig.rules
if command -v udevadm >/dev/null && udevadm verify --help >/dev/null 2>&1; then
  udevadm verify "$rules" || fail "udevadm verify $rules"
else
  # Each rule line is KEY[{attr}] OP "value" pairs joined by commas; no line continuations.
  bad=$(awk '
    /^[ \t]*(#|$)/ { next }
    {
      line = $0
      while (line != "") {
        if (!match(line, /^[ \t]*[A-Z]+([{][^}]*[}])?[ \t]*(==|!=|\+=|-=|:=|=)[ \t]*"[^"]*"[ \t]*(,|$)/)) {
          print FILENAME ":" FNR ": cannot parse: " line; break
        }
        pair = substr(line, RSTART, RLENGTH); line = substr(line, RSTART + RLENGTH)
        key = pair; sub(/^[ \t]*/, "", key); sub(/[^A-Z].*/, "", key)
        if (key !~ /^(ACTION|DEVPATH|KERNELS?|NAME|SYMLINK|SUBSYSTEMS?|DRIVERS?|ATTRS?|SYSCTL|ENV|CONST|TAGS?|TEST|PROGRAM|RESULT|OWNER|GROUP|MODE|SECLABEL|RUN|LABEL|GOTO|IMPORT|OPTIONS)$/)
          print FILENAME ":" FNR ": unknown key " key
        # udev writes USB ids as four lower-case hex digits; anything else never matches.
        if (pair ~ /id(Vendor|Product)[}]/ && pair !~ /"[0-9a-f][0-9a-f][0-9a-f][0-9a-f]"/)
          print FILENAME ":" FNR ": USB id not 4 lower-case hex digits: " pair
      }
    }' "$rules")
  [ -z "$bad" ] || { printf '%s\n' "$bad"; fail "udev rules"; }
fi
echo "ok: rigd.service verifies, man pages lint clean, completion and udev rules check out"
