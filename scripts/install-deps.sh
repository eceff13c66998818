#!/usr/bin/env bash
# Installs the Debian 12 packages needed to build and test lidar-denoise.
# Idempotent: does nothing (no apt-get at all) when every package is already present; then
# installs the interop tests' pinned npm packages (npm ci) if they are missing or outdated.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libpcap-dev libboost-dev libgtest-dev libgmock-dev libbenchmark-dev
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libspdlog-dev
  # oneDNN's CMake config insists on OpenCL (Debian builds it with the GPU runtime); we use
  # its CPU engine only, but the headers must be there for find_package(dnnl) to succeed.
  libdnnl-dev ocl-icd-opencl-dev
  cyclonedds-dev cyclonedds-tools
  libzstd-dev zlib1g-dev  # MCAP recording: zstd chunks, CRC-32
  libssl-dev  # MD5 for the Ouster digest tests (ouster-sdk hashes decoded fields)
  libpng-dev  # lidar-denoise render / eval --render (viz/)
  python3 python3-numpy
  qemu-user  # runs the portable build on an emulated AVX2-only CPU (NnIsa test) and ARM64 tests
  # ARM64 cross build of core/ (scripts/test-arm64.sh): the cross compiler and C library, and
  # the one target library core/nn links that is not header-only (OpenSSL's libcrypto, from
  # Debian's arm64 archive through multiarch). GoogleTest is built from libgtest-dev's sources.
  g++-aarch64-linux-gnu libc6-dev-arm64-cross libssl-dev:arm64
  clang-format  # scripts/check-format.sh (.clang-format)
  clang libclang-rt-14-dev  # scripts/fuzz.sh: libFuzzer and the sanitizer runtimes of clang 14
)
# Training and golden-tensor regeneration only: LIDAR_DENOISE_WITH_TORCH=1 adds torch.
if [[ "${LIDAR_DENOISE_WITH_TORCH:-0}" == "1" ]]; then
  packages+=(python3-torch)
fi
# scripts/lint.sh only: LIDAR_DENOISE_WITH_LINT=1 adds clang-tidy (and the clang tools it needs).
if [[ "${LIDAR_DENOISE_WITH_LINT:-0}" == "1" ]]; then
  packages+=(clang-tidy)
fi

# The interop tests (tests/interop/) run Foxglove's JavaScript readers. A node installed
# otherwise (it may bundle its own npm) is used as it is.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi

# Their npm packages, pinned by tests/interop/package-lock.json (again whenever it changes).
install_interop_packages() {
  local dir
  dir="$(dirname "$0")/../tests/interop"
  if [[ ! -f "$dir/node_modules/.package-lock.json" || "$dir/package-lock.json" -nt "$dir/node_modules/.package-lock.json" ]]; then
    echo "install-deps: npm ci in tests/interop"
    (cd "$dir" && npm ci --no-audit --no-fund)
  fi
}

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#packages[@]} packages present"
  install_interop_packages
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
# Packages of another architecture (name:arch) need that architecture enabled before the update.
for p in "${missing[@]}"; do
  if [[ "$p" == *:* ]] && ! dpkg --print-foreign-architectures | grep -qx "${p##*:}"; then
    $SUDO dpkg --add-architecture "${p##*:}"
  fi
done
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
install_interop_packages
