# Helpers shared by the systemd tests (sourced). Every test works in its own temp dir,
# removed on exit, and reports with `fail`.

failures=0
indent() { while IFS= read -r l; do echo "  $l"; done; }
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

# make_tmp <name>: a fresh temp dir in $tmp, removed when the script exits.
make_tmp() {
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/flockd-$1.XXXXXX")
  trap 'rm -rf "$tmp"' EXIT
}

# analyze_verify <unit file> [extra systemd-analyze options...]: 0 when systemd-analyze
# verify has nothing to say about the unit; otherwise prints what it said and returns 1.
#
# systemd-analyze verify exits 0 on warnings (an unknown key, a bad value, an unknown
# section are "ignoring" lines on stderr), so its output is the verdict, not its status.
# Observed with systemd 252 in a container where systemd is not PID 1: a clean unit prints
# nothing at all, and there is no environmental noise to filter. What a host adds is about
# other units (distro units pulled in as default dependencies, generators): those lines are
# not ours, so only lines naming our unit file or unit count, and --recursive-errors=no
# keeps the status about this unit alone. --man=no: Documentation= is a file:// link.
analyze_verify() {
  local unit=$1
  shift
  local out rc=0 ours
  out=$(systemd-analyze verify --man=no --recursive-errors=no "$@" "$unit" 2>&1) || rc=$?
  ours=$(grep -F -e "$unit" -e "$(basename "$unit")" <<<"$out" || true)
  if [[ -n "$out" && -z "$ours" ]]; then
    echo "systemd-analyze verify said (not about $(basename "$unit"), ignored):" >&2
    indent <<<"$out" >&2
  fi
  if [[ $rc -ne 0 || -n "$ours" ]]; then
    echo "systemd-analyze verify $unit: status $rc" >&2
    [[ -n "$ours" ]] && indent <<<"$ours" >&2
    return 1
  fi
  return 0
}

# check_sysusers_syntax <file>: every line is a comment, blank, or a u/g/m/r line whose
# fields sysusers.d(5) accepts (name, id, a quoted GECOS, home, shell).
check_sysusers_syntax() {
  local line n=0 entries=0
  local name='[a-z_][a-z0-9_-]{0,30}'
  local re_u="^u[[:space:]]+${name}[[:space:]]+(-|[0-9]+(:([0-9]+|${name}))?|/[^[:space:]]+)[[:space:]]+(\"[^\"]*\"|-)([[:space:]]+(/[^[:space:]]*|-)([[:space:]]+(/[^[:space:]]*|-))?)?[[:space:]]*$"
  local re_g="^g[[:space:]]+${name}[[:space:]]+(-|[0-9]+)[[:space:]]*$"
  local re_m="^m[[:space:]]+${name}[[:space:]]+${name}[[:space:]]*$"
  while IFS= read -r line || [[ -n "$line" ]]; do
    n=$((n + 1))
    [[ -z "${line//[[:space:]]/}" || "$line" =~ ^[[:space:]]*# ]] && continue
    entries=$((entries + 1))
    [[ "$line" =~ $re_u || "$line" =~ $re_g || "$line" =~ $re_m ]] ||
      fail "$1:$n: not a sysusers.d line: $line"
  done <"$1"
  [[ $entries -gt 0 ]] || fail "$1: no entries"
}

# check_tmpfiles_syntax <file>: every entry is "Type Path Mode User Group Age [Argument]"
# with an absolute path and an octal mode (or -), as tmpfiles.d(5) has them.
check_tmpfiles_syntax() {
  local line n=0 entries=0
  local re='^[dDeEvqQpLcbCxXrRzZtThHaAfFw][+!=~^-]*[[:space:]]+/[^[:space:]]*[[:space:]]+(-|~?:?[0-7]{3,4})[[:space:]]+[^[:space:]]+[[:space:]]+[^[:space:]]+[[:space:]]+[^[:space:]]+([[:space:]]+.*)?$'
  while IFS= read -r line || [[ -n "$line" ]]; do
    n=$((n + 1))
    [[ -z "${line//[[:space:]]/}" || "$line" =~ ^[[:space:]]*# ]] && continue
    entries=$((entries + 1))
    [[ "$line" =~ $re ]] || fail "$1:$n: not a tmpfiles.d line: $line"
  done <"$1"
  [[ $entries -gt 0 ]] || fail "$1: no entries"
}
