#!/bin/bash
# The installed tree is complete and consistent:
#   install_tree.sh <cmake> <build dir>
# 1. DESTDIR=<tmp>/root cmake --install <build> --prefix /usr, as an operator installs (the
#    unit, sysusers, tmpfiles, udev rules, /etc/flockd/flockd.yaml, docs, the binaries), the
#    unit's paths are /usr/bin and /etc, the installed config is valid, the group names
#    agree, and sysusers/tmpfiles accept their files (for real, under a temp --root);
#    a second install keeps an edited /etc/flockd/flockd.yaml.
# 2. cmake --install <build> --prefix <tmp>/pfx: the unit follows the install-time prefix,
#    and systemd-analyze verify accepts the installed unit with its installed binary.
set -euo pipefail
cmake=$1 build=$2
source "$(dirname "$0")/lib.sh"
make_tmp install

need_file() { [[ -f "$1" ]] || fail "missing: ${1#"$tmp"}"; }
need_exe() { [[ -x "$1" && -f "$1" ]] || fail "missing or not executable: ${1#"$tmp"}"; }
value_of() { sed -n "s/^$2=//p" "$1"; }  # value_of <unit> <key>: every value of key

# ---- 1. the operator's install: --prefix /usr into a DESTDIR ----------------------------
root=$tmp/root
DESTDIR=$root "$cmake" --install "$build" --prefix /usr >"$tmp/install.log" 2>&1 || {
  cat "$tmp/install.log" >&2
  fail "cmake --install --prefix /usr failed"
  exit 1
}
unit=$root/usr/lib/systemd/system/flockd.service
sysusers=$root/usr/lib/sysusers.d/flockd.conf
tmpfiles=$root/usr/lib/tmpfiles.d/flockd.conf
rules=$root/usr/lib/udev/rules.d/70-flockd-crazyradio.rules
conf=$root/etc/flockd/flockd.yaml
for f in "$unit" "$sysusers" "$tmpfiles" "$rules" "$conf" \
  "$root/usr/share/doc/flockd/flockd.yaml" "$root/usr/share/doc/flockd/operations.md"; do
  need_file "$f"
done
for b in flockd flockctl flockd-capture; do need_exe "$root/usr/bin/$b"; done

if [[ -f "$unit" ]]; then
  ! grep -n '@[A-Za-z_]*@' "$unit" || fail "unit has unexpanded placeholders"
  [[ "$(value_of "$unit" ExecStart)" == "/usr/bin/flockd --config /etc/flockd/flockd.yaml" ]] ||
    fail "ExecStart is '$(value_of "$unit" ExecStart)'"
  [[ "$(value_of "$unit" Documentation)" == "file:///usr/share/doc/flockd/operations.md" ]] ||
    fail "Documentation is '$(value_of "$unit" Documentation)'"
  [[ "$(value_of "$unit" User)" == flockd && "$(value_of "$unit" Group)" == flockd ]] ||
    fail "unit does not run as flockd:flockd"
  [[ "$(value_of "$unit" RuntimeDirectory)" == flockd ]] || fail "RuntimeDirectory is not flockd"
  [[ "$(value_of "$unit" StateDirectory)" == flockd ]] || fail "StateDirectory is not flockd"
fi

# The installed config is valid, flies real dongles, and its socket is where the unit's
# RuntimeDirectory= is, owned by the group the udev rule and sysusers name.
if [[ -f "$conf" && -x "$root/usr/bin/flockd" ]]; then
  "$root/usr/bin/flockd" --config "$conf" --check-config >"$tmp/check.log" 2>&1 ||
    fail "installed flockd.yaml: $(cat "$tmp/check.log")"
  printed=$("$root/usr/bin/flockd" --config "$conf" --print-config) || fail "--print-config failed"
  grep -qx '    driver: crazyradio' <<<"$printed" || fail "config: a radio is not driver: crazyradio"
  ! grep -q 'driver: mock' <<<"$printed" || fail "config: a radio is driver: mock"
  grep -qx '  socket: "/run/flockd/control.sock"' <<<"$printed" ||
    fail "config: control.socket is not /run/flockd/control.sock"
  grep -qx '  group: "flockd"' <<<"$printed" || fail "config: control.group is not flockd"
  grep -qx '  mode: "0660"' <<<"$printed" || fail "config: control.mode is not 0660"
fi

# udev: both the Crazyradio (1915:7777) and the Crazyflie on USB (0483:5740), group flockd,
# 0660, a .device unit; nothing but exact usb VID:PID matches.
if [[ -f "$rules" ]]; then
  rule_re='^SUBSYSTEM=="usb", ATTRS\{idVendor\}=="[0-9a-f]{4}", ATTRS\{idProduct\}=="[0-9a-f]{4}", MODE="0660", GROUP="flockd"(, TAG\+="systemd")?$'
  n=0
  while IFS= read -r line || [[ -n "$line" ]]; do
    n=$((n + 1))
    [[ -z "${line//[[:space:]]/}" || "$line" =~ ^[[:space:]]*# ]] && continue
    [[ "$line" =~ $rule_re ]] || fail "udev rules:$n: unexpected rule: $line"
  done <"$rules"
  for id in 1915:7777 0483:5740; do
    grep -qE "ATTRS\{idVendor\}==\"${id%:*}\", ATTRS\{idProduct\}==\"${id#*:}\", MODE=\"0660\", GROUP=\"flockd\", TAG\+=\"systemd\"" \
      "$rules" || fail "udev rules: no rule for $id (0660, group flockd, TAG+=systemd)"
  done
fi

# sysusers / tmpfiles: the line syntax, then the real tools under a temp root (as root
# only: tmpfiles chowns to flockd). systemd 252's sysusers has --dry-run, tmpfiles has not;
# both take --root, which keeps this off the host. They warn and exit 0 on lines they
# ignore, so any output naming the file fails too.
check_sysusers_syntax "$sysusers"
check_tmpfiles_syntax "$tmpfiles"
grep -qE '^u[[:space:]]+flockd[[:space:]]' "$sysusers" || fail "sysusers: no user flockd"
grep -qE '^d[[:space:]]+/var/lib/flockd[[:space:]]+0750[[:space:]]+flockd[[:space:]]+flockd' \
  "$tmpfiles" || fail "tmpfiles: no /var/lib/flockd 0750 flockd flockd"
if [[ $(id -u) -eq 0 ]] && command -v systemd-sysusers >/dev/null &&
  command -v systemd-tmpfiles >/dev/null; then
  sysroot=$tmp/sysroot
  mkdir -p "$sysroot/etc"
  out=$(systemd-sysusers --root="$sysroot" "$sysusers" 2>&1) || fail "systemd-sysusers: $out"
  ! grep -F "$sysusers" <<<"$out" || fail "systemd-sysusers warned"
  grep -q '^flockd:x:[0-9]*:[0-9]*:flockd Crazyflie swarm station:/var/lib/flockd:' \
    "$sysroot/etc/passwd" || fail "systemd-sysusers did not create user flockd"
  grep -q '^flockd:x:' "$sysroot/etc/group" || fail "systemd-sysusers did not create group flockd"
  out=$(systemd-tmpfiles --root="$sysroot" --create "$tmpfiles" 2>&1) ||
    fail "systemd-tmpfiles: $out"
  ! grep -F "$tmpfiles" <<<"$out" || fail "systemd-tmpfiles warned"
  uid=$(awk -F: '$1 == "flockd" { print $3 }' "$sysroot/etc/passwd")
  gid=$(awk -F: '$1 == "flockd" { print $3 }' "$sysroot/etc/group")
  [[ "$(stat -c '%a %u %g' "$sysroot/var/lib/flockd" 2>/dev/null)" == "750 $uid $gid" ]] ||
    fail "/var/lib/flockd is not 0750 flockd:flockd"
else
  echo "note: not root: sysusers/tmpfiles checked for syntax only"
fi

# Upgrades keep the operator's config.
if [[ -f "$conf" ]]; then
  echo "# edited by the operator" >>"$conf"
  DESTDIR=$root "$cmake" --install "$build" --prefix /usr >"$tmp/install2.log" 2>&1 ||
    fail "second install failed: $(cat "$tmp/install2.log")"
  tail -n 1 "$conf" | grep -qx '# edited by the operator' ||
    fail "a second install overwrote /etc/flockd/flockd.yaml"
fi

# ---- 2. a plain prefix: the unit follows it ----------------------------------------------
pfx=$tmp/pfx
"$cmake" --install "$build" --prefix "$pfx" >"$tmp/install3.log" 2>&1 ||
  fail "cmake --install --prefix $pfx failed: $(cat "$tmp/install3.log")"
unit2=$pfx/lib/systemd/system/flockd.service
need_file "$unit2"
need_file "$pfx/etc/flockd/flockd.yaml"
if [[ -f "$unit2" ]]; then
  [[ "$(value_of "$unit2" ExecStart)" == "$pfx/bin/flockd --config $pfx/etc/flockd/flockd.yaml" ]] ||
    fail "prefix install: ExecStart is '$(value_of "$unit2" ExecStart)'"
  if command -v systemd-analyze >/dev/null; then
    analyze_verify "$unit2" || fail "systemd-analyze verify on the installed unit"
  fi
fi

[[ $failures -eq 0 ]] || exit 1
echo "OK: installed tree complete"
