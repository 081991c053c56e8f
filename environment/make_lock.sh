#!/usr/bin/env bash
# Regenerate environment/requirements.lock from a throw-away venv (run via `make lock`).
# Usage: environment/make_lock.sh PYTHON LOCKFILE SPEC...
set -euo pipefail
python=$1 lock=$2; shift 2
tmp=$(mktemp -d "${TMPDIR:-/tmp}/mobman-lock.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$python" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install --quiet "$@"
"$tmp/venv/bin/python" -m pip check
spec=$(printf '%q ' "$@")
{
  echo "# Exact pins of the whole mobman environment (runtime, test and book dependencies)."
  echo "# Made by \`make lock\` (environment/make_lock.sh) on $(date -u +%Y-%m-%d) with"
  echo "# $("$tmp/venv/bin/python" -VV | head -n1) on $(uname -sm):"
  echo "#   python3 -m venv <tmp>; <tmp>/bin/pip install ${spec% }"
  echo "#   <tmp>/bin/pip freeze --all --exclude-editable   (minus pip itself and mobman)"
  echo "# Regenerate with \`make lock\`; install with \`make venv\`."
  "$tmp/venv/bin/python" -m pip freeze --all --exclude-editable | grep -viE '^(pip|mobman)( |=|@|$)'
} > "$lock.tmp"
mv "$lock.tmp" "$lock"
echo "wrote $lock ($(grep -vc '^#' "$lock") pins)"
