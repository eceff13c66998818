# Cross build for 64-bit ARM Linux with Debian's cross compiler (g++-aarch64-linux-gnu) and
# the target's libraries from Debian's multiarch packages (libssl-dev:arm64). Header-only
# dependencies (Eigen, nlohmann-json) come from the build machine's /usr/include. Binaries
# run under qemu-user (qemu-aarch64 -L /usr/aarch64-linux-gnu); scripts/test-arm64.sh drives it.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# Libraries and package configs of the target only: never link the build machine's x86-64
# ones. Headers may come from /usr/include (architecture-independent), programs run here.
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
# pkg-config (FindOpenSSL asks it first) must describe the target's libraries too.
set(ENV{PKG_CONFIG_LIBDIR} /usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig)

# Test discovery (gtest_discover_tests) and ctest run the target's binaries through qemu.
find_program(LDN_QEMU_AARCH64 qemu-aarch64)
if(LDN_QEMU_AARCH64)
  # The C library of the cross toolchain first: the multiarch one that libssl-dev:arm64 pulls
  # in is listed in the build machine's ld.so.cache and must not be mixed with the cross
  # toolchain's dynamic loader (threads hang).
  set(CMAKE_CROSSCOMPILING_EMULATOR ${LDN_QEMU_AARCH64} -L /usr/aarch64-linux-gnu
      -E LD_LIBRARY_PATH=/usr/aarch64-linux-gnu/lib)
endif()
