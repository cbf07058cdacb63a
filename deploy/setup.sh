#!/usr/bin/env bash
# Installs the Debian packages of deploy/packages.txt that are missing, and the npm tools of
# deploy/tools into build/tools; does nothing when all are present. Idempotent; needs root (or
# sudo) only when a Debian package is missing.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

mapfile -t wanted < <(grep -v '^\s*#' "$here/packages.txt" | grep -v '^\s*$')
missing=()
for pkg in "${wanted[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done

sudo_cmd=()
[[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup: all ${#wanted[@]} packages present"
else
  echo "setup: installing ${#missing[@]} missing packages: ${missing[*]}"
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# npm tools, pinned by deploy/tools/package-lock.json, into build/tools (not committed; the
# openapi_lint test runs build/tools/node_modules/.bin/redocly). The one network use outside
# apt: nothing at build or test time. Debian's nodejs 18 and npm 9 only when npm is missing
# (the pinned redocly 1.34 runs on them).
tools_dir=$here/../build/tools
if cmp -s "$here/tools/package-lock.json" "$tools_dir/installed.lock" &&
  [[ -x "$tools_dir/node_modules/.bin/redocly" ]]; then
  echo "setup: npm tools present"
else
  if ! command -v npm >/dev/null; then
    echo "setup: installing Debian's nodejs and npm"
    "${sudo_cmd[@]}" apt-get update -qq
    "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends nodejs npm
  fi
  echo "setup: installing the npm tools of deploy/tools into build/tools"
  mkdir -p "$tools_dir"
  rm -f "$tools_dir/installed.lock"
  cp "$here/tools/package.json" "$here/tools/package-lock.json" "$tools_dir/"
  # No install scripts: the tools need none, and none should run at setup.
  (cd "$tools_dir" && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error)
  cp "$here/tools/package-lock.json" "$tools_dir/installed.lock"  # only once complete
fi
