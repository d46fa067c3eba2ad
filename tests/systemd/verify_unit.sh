#!/bin/bash
# systemd-analyze on flockd.service rendered with ExecStart = the build tree's flockd
# (verify checks that the binary exists).
#   verify_unit.sh verify   <cmake> <systemd/flockd_unit.cmake> <flockd>
#     the unit as shipped: systemd-analyze verify has nothing to say.
#   verify_unit.sh typos    <cmake> <systemd/flockd_unit.cmake> <flockd>
#     the check itself: a misspelt key, a bad value, an unknown section and a missing
#     binary each make it fail, naming the line.
#   verify_unit.sh security <cmake> <systemd/flockd_unit.cmake> <flockd>
#     the hardening does not regress: systemd-analyze security --offline exposure <= 2.5.
set -euo pipefail
mode=$1 cmake=$2 renderer=$3 flockd=$4
source "$(dirname "$0")/lib.sh"

command -v systemd-analyze >/dev/null || { echo "SKIP: no systemd-analyze"; exit 77; }
[[ "$(basename "$flockd")" == flockd ]] || { echo "FAIL: $flockd is not named flockd"; exit 1; }
make_tmp verify
unit=$tmp/flockd.service
"$cmake" -DOUT="$unit" -DBINDIR="$(dirname "$flockd")" -DSYSCONFDIR=/etc \
  -DDOCDIR=/usr/share/doc/flockd -P "$renderer"
grep -qxF "ExecStart=$flockd --config /etc/flockd/flockd.yaml" "$unit" ||
  fail "ExecStart is not $flockd --config /etc/flockd/flockd.yaml"

case $mode in
  verify)
    analyze_verify "$unit" || fail "systemd-analyze verify reported problems"
    ;;
  typos)
    # <sed expression> <what the report must name>
    cases=(
      's/^ProtectHome=yes$/ProtectHoem=yes/|ProtectHoem'
      's/^WatchdogSec=2s$/WatchdogSec=2x/|2x'
      's/^\[Install\]$/[Instal]/|Instal'
      "s#^ExecStart=[^ ]*#ExecStart=$tmp/no-such-flockd#|no-such-flockd"
    )
    for c in "${cases[@]}"; do
      expr=${c%|*} want=${c##*|}
      bad=$tmp/bad/flockd.service
      mkdir -p "$tmp/bad"
      sed -e "$expr" "$unit" >"$bad"
      cmp -s "$unit" "$bad" && { fail "sed '$expr' changed nothing"; continue; }
      if report=$(analyze_verify "$bad" 2>&1); then
        fail "not caught: $expr"
      elif ! grep -qF "$want" <<<"$report"; then
        fail "caught '$expr' but the report does not name '$want': $report"
      else
        echo "caught: $expr"
      fi
    done
    ;;
  security)
    # Exposure is 0..10; --threshold is in tenths. 1.7 today (the USB device, netlink,
    # realtime and memlock grants are what is left); a regression above 2.5 fails.
    out=$(systemd-analyze security --offline=yes --threshold=25 "$unit" 2>&1) || {
      echo "$out" >&2
      fail "systemd-analyze security: exposure above 2.5"
    }
    grep -F "Overall exposure level" <<<"$out" || true
    ;;
  *)
    echo "usage: $0 verify|typos|security <cmake> <flockd_unit.cmake> <flockd>" >&2
    exit 64
    ;;
esac

[[ $failures -eq 0 ]] || exit 1
echo "OK: $mode"
