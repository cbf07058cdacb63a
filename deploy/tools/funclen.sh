#!/usr/bin/env bash
# deploy/tools/funclen.sh [MIN] [DIR...]: function definitions (lambdas count towards their
# enclosing function) longer than MIN lines (default 120), longest first, from ctags' line
# ranges. Default folders: the production modules.
set -euo pipefail
min=${1:-120}
shift || true
(($#)) || set -- ilf render server capture tracking
ctags -R --languages=C++ --c++-kinds=f --fields=+neK -x \
  --_xformat='%{end} %{line} %{kind} %{scope} %N %F' -o - "$@" 2>/dev/null |
  awk -v min="$min" '$3 == "function" && $5 !~ /^__anon/ {
    n = $1 - $2 + 1
    if (n > min) printf "%5d %s:%d %s%s\n", n, $6, $2, ($4 == "-" ? "" : $4 "::"), $5
  }' | sort -rn
