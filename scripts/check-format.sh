#!/usr/bin/env bash
# Checks that the tracked C++ sources are formatted as .clang-format says.
#
#   scripts/check-format.sh          list the files clang-format would change; exit 1 if any
#   scripts/check-format.sh --fix    reformat them in place
#   scripts/check-format.sh [--fix] FILE ...   only these files
#
# The files are the tracked *.cpp, *.cc, *.hpp and *.h (git ls-files); nothing under build/
# or other untracked trees is looked at. Exits 2 on a usage error or a missing clang-format.
# The reference formatter is Debian 12's clang-format 14 (another major version may format
# some constructs differently); CLANG_FORMAT=path picks another binary.
set -euo pipefail
cd "$(dirname "$0")/.."

fix=0
files=()
for arg in "$@"; do
  case "$arg" in
    --fix) fix=1 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "check-format: unknown option $arg (see --help)" >&2; exit 2 ;;
    *) files+=("$arg") ;;
  esac
done

clang_format=${CLANG_FORMAT:-clang-format}
command -v "$clang_format" >/dev/null || {
  echo "check-format: $clang_format not found (scripts/install-deps.sh installs it)" >&2; exit 2; }

version=$("$clang_format" --version | grep -oE 'version [0-9]+' | grep -oE '[0-9]+' || true)
if [[ "$version" != "14" ]]; then
  echo "check-format: warning: clang-format ${version:-of unknown version}, the reference is 14" >&2
fi

if [[ ${#files[@]} -eq 0 ]]; then
  mapfile -t files < <(git ls-files '*.cpp' '*.cc' '*.hpp' '*.h')
fi

if [[ $fix -eq 1 ]]; then
  printf '%s\n' "${files[@]}" | xargs -r "$clang_format" -i --style=file
  echo "check-format: formatted ${#files[@]} file(s)"
  exit 0
fi

for f in "${files[@]}"; do
  [[ -f "$f" ]] || { echo "check-format: no such file: $f" >&2; exit 2; }
done

bad=()
for f in "${files[@]}"; do
  if ! "$clang_format" --dry-run -Werror --style=file "$f" >/dev/null 2>&1; then bad+=("$f"); fi
done
if [[ ${#bad[@]} -gt 0 ]]; then
  echo "check-format: ${#bad[@]} of ${#files[@]} file(s) are not formatted:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "check-format: run scripts/check-format.sh --fix (or clang-format -i FILE) to format them" >&2
  exit 1
fi
echo "check-format: all ${#files[@]} file(s) are formatted"
