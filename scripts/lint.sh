#!/usr/bin/env bash
# Runs clang-tidy (the checks of .clang-tidy: function size and naming) over the project's
# sources, with the compile commands of build/ (cmake --preset default writes them).
#
#   scripts/lint.sh [-j N] [FILE ...]
#
# Without FILE: every tracked .cpp in build/compile_commands.json (generated code and
# third-party headers are not checked). A header given as FILE is checked through the first
# tracked source that includes it. Warnings in a header are printed once, however many sources
# include it. Exits 1 when there is any warning, 2 on a usage error.
#
# clang-tidy parses each file fully (Eigen-heavy ones take a while): give it the cores you can
# spare with -j (default: all of them), e.g. `nice -n 10 scripts/lint.sh -j 2`.
# The AVX-512 kernels (core/nn/src/kernels/avx512/) are compiled by GCC only (`!__clang__`),
# so clang-tidy sees little of them; scripts/function-lengths.py measures their functions too.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

jobs=$(nproc)
files=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -j) [[ $# -ge 2 ]] || { echo "lint: -j needs a number" >&2; exit 2; }; jobs=$2; shift 2 ;;
    -j*) jobs=${1#-j}; shift ;;
    -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; files+=("$@"); break ;;
    -*) echo "lint: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) files+=("$1"); shift ;;
  esac
done
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || { echo "lint: -j wants a positive number, got '$jobs'" >&2; exit 2; }

command -v ninja >/dev/null || { echo "lint: ninja not found (scripts/install-deps.sh)" >&2; exit 2; }
command -v clang-tidy >/dev/null || {
  echo "lint: clang-tidy not found (LIDAR_DENOISE_WITH_LINT=1 scripts/install-deps.sh installs it)" >&2; exit 2; }
db=build/compile_commands.json
if [[ ! -f "$db" ]]; then
  echo "lint: $db missing; configuring build/ (cmake --preset default)" >&2
  cmake --preset default >/dev/null
fi
# Headers generated at build time (the DDS types idlc makes from rt/idl/) must exist for the
# sources that include them to parse; generating them builds nothing else.
mapfile -t generated < <(ninja -C build -t targets all 2>/dev/null |
  awk -F': ' '$2 ~ /CUSTOM_COMMAND/ && $1 ~ /\.(h|hpp)$/ && $1 !~ /^\// {print $1}')
if [[ ${#generated[@]} -gt 0 ]]; then
  ninja -C build "${generated[@]}" >/dev/null
fi

# The tracked sources that have a compile command.
mapfile -t known < <(git ls-files '*.cpp' '*.cc' | while read -r f; do
  grep -qF "\"file\": \"$root/$f\"" "$db" && echo "$f"; done)

if [[ ${#files[@]} -eq 0 ]]; then
  files=("${known[@]}")
else
  resolved=()
  for f in "${files[@]}"; do
    f=$(realpath --relative-to="$root" "$f")
    case "$f" in
      *.hpp|*.h)
        # The name it is included by: the path below include/ for a public header.
        if [[ "$f" == */include/* ]]; then inc=${f#*/include/}; else inc=$(basename "$f"); fi
        inc=${inc//./\\.}
        src=$(printf '%s\n' "${known[@]}" | while read -r s; do
          grep -qE "#include [\"<]([^\">]*/)?${inc}[\">]" "$s" && { echo "$s"; break; }; done || true)
        if [[ -z "$src" ]]; then echo "lint: no source includes $f" >&2; exit 2; fi
        resolved+=("$src") ;;
      *)
        if ! printf '%s\n' "${known[@]}" | grep -qxF "$f"; then
          echo "lint: $f has no compile command in $db" >&2; exit 2
        fi
        resolved+=("$f") ;;
    esac
  done
  mapfile -t files < <(printf '%s\n' "${resolved[@]}" | sort -u)
fi

logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
echo "lint: clang-tidy on ${#files[@]} file(s), $jobs at a time" >&2
# Only the project's own headers; the .h files generated into build/ (IDL) are left out.
header_filter="^$root/(apps|bench|core|drivers|rt|sim|tests)/.*\\.hpp\$"
# shellcheck disable=SC2016  # $1..$3 are the inner shell's arguments
printf '%s\n' "${files[@]}" | xargs -P "$jobs" -I{} sh -c \
  'clang-tidy -p build --quiet --header-filter="$1" "$2" > "$3/$(echo "$2" | tr / _).log" 2>&1 || true' \
  sh "$header_filter" {} "$logs"

# One block per diagnostic (its first line and the notes and source excerpt under it), printed
# once even when several sources include the header it is in.
report=$(cat "$logs"/*.log | awk -v root="$root/" '
  /^[^ ].*:[0-9]+:[0-9]+: (warning|error): / { key = $0; sub(root, "", key); keys[++n] = key; cur = key; next }
  /^[0-9]+ warnings? (and [0-9]+ errors? )?generated/ || /^Suppressed [0-9]+ warnings/ || /^Use -header-filter/ { cur = ""; next }
  cur != "" { sub(root, ""); body[cur] = body[cur] $0 "\n" }
  END { for (i = 1; i <= n; i++) if (!(keys[i] in seen)) { seen[keys[i]] = 1; printf "%s\n%s", keys[i], body[keys[i]] } }')

if [[ -z "$report" ]]; then
  echo "lint: clean" >&2
  exit 0
fi
printf '%s\n' "$report"
count=$(printf '%s\n' "$report" | grep -cE '^[^ ].*:[0-9]+:[0-9]+: (warning|error): ')
echo "lint: $count diagnostic(s):" >&2
printf '%s\n' "$report" | grep -oE '^[^ ].*: (warning|error): .*\[[a-z.-]+(,[a-z.-]+)*\]$' |
  grep -oE '\[[a-z.-]+\]$' | sort | uniq -c | sort -rn >&2
exit 1
