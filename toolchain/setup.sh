#!/usr/bin/env bash
# Installs, with apt-get, everything the build, the programs and the tests need.
# Idempotent: packages already present are skipped, so a second run is fast and
# touches nothing. Needs root (or sudo) on Debian 12 (bookworm).
#
#   toolchain/setup.sh            # everything (build, tests, benchmarks, cross check)
#   toolchain/setup.sh --minimal  # only what builds and runs the native programs
#
# The full set-up also enables Debian's multiarch for arm64 (dpkg --add-architecture
# arm64, once) and installs the libraries of the aarch64 cross build as :arm64
# packages; they come from Debian's archive like the rest.
set -euo pipefail

minimal=0
native_arch=$(dpkg --print-architecture)
foreign_arch=""
for arg in "$@"; do
  case "$arg" in
    --minimal) minimal=1 ;;
    -h | --help)
      sed -n '2,11p' "$0"
      exit 0
      ;;
    *)
      echo "setup.sh: unknown option '$arg' (try --help)" >&2
      exit 2
      ;;
  esac
done

# What each package is for; keep this list the single source of truth.
pkgs=(
  # build
  build-essential cmake ninja-build pkg-config git ca-certificates
  # libraries (headers + CMake packages)
  libeigen3-dev libccd-dev cyclonedds-dev cyclonedds-tools nlohmann-json3-dev libtinyxml2-dev
  libyaml-cpp-dev
  # tests and benchmarks
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  # timing reference (cyclictest) and plots (PNG via gnuplot's png terminal)
  rt-tests gnuplot-nox
  # style check
  clang-format-14
)
if [ "$minimal" -eq 0 ]; then
  pkgs+=(
    # aarch64 cross build, run under qemu-user
    g++-aarch64-linux-gnu qemu-user
    # socketcan tests: vcan0 natively, or in a VM where the kernel has no CAN (vcan-vm.sh)
    qemu-system-x86 busybox-static cpio xz-utils kmod iproute2 can-utils
    # an independent collision library, the reference of contact/'s differential
    # test and benchmark (test-only: the library never links it)
    libfcl-dev
  )
  # The target's libraries for the aarch64 cross build (toolchain/aarch64-linux-gnu.cmake),
  # from Debian's multiarch archive into /usr/lib/aarch64-linux-gnu; headers are
  # shared with the native packages, Eigen is header-only. Not libyaml-cpp-dev:arm64:
  # in Debian 12 it is not co-installable (no Multi-Arch: same) and would remove the
  # native libyaml-cpp-dev; only the programs use YAML, and they are not cross built.
  # Not libc6-dev:arm64 either: the cross libc (libc6-dev-arm64-cross) is linked,
  # and its install would upgrade unrelated native packages to the archive's versions.
  if [ "$native_arch" != arm64 ]; then foreign_arch=arm64; fi
  pkgs+=(libtinyxml2-dev:arm64 libccd-dev:arm64)
fi

# installed NAME[:ARCH]: NAME is installed for ARCH (default: this machine's), or
# for all architectures. With multiarch, dpkg-query lists one line per
# architecture a package is installed for. (Captured before grep reads it: no
# early exit of grep -q into the pipe under pipefail.)
installed() {
  local name=${1%%:*} arch=${1#*:} lines
  [ "$name" != "$1" ] || arch=$native_arch
  lines=$(dpkg-query -W -f='${Status}|${Architecture}\n' "$name" 2>/dev/null) || true
  grep -qE "^install ok installed\|($arch|all)\$" <<<"$lines"
}

missing=()
for p in "${pkgs[@]}"; do
  installed "$p" || missing+=("$p")
done

add_arch=0
if [ -n "$foreign_arch" ] && ! grep -qx "$foreign_arch" <<<"$(dpkg --print-foreign-architectures)"; then
  add_arch=1
fi

if [ "${#missing[@]}" -eq 0 ] && [ "$add_arch" -eq 0 ]; then
  echo "setup.sh: all ${#pkgs[@]} packages already installed"
  exit 0
fi

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then
    sudo_cmd=(sudo)
  else
    if [ "$add_arch" -eq 1 ]; then
      echo "setup.sh: need root to enable the $foreign_arch architecture (dpkg --add-architecture)" >&2
    fi
    if [ "${#missing[@]}" -gt 0 ]; then
      echo "setup.sh: need root to install: ${missing[*]}" >&2
    fi
    echo "          run it as root, or install sudo" >&2
    exit 1
  fi
fi

export DEBIAN_FRONTEND=noninteractive
if [ "$add_arch" -eq 1 ]; then
  echo "setup.sh: enabling the $foreign_arch architecture (dpkg --add-architecture $foreign_arch)"
  "${sudo_cmd[@]}" dpkg --add-architecture "$foreign_arch"
fi
# Always an update here: a new architecture's package lists come only with the
# next update (even where every native package is installed already), and the
# lists of a fresh machine may be missing or old.
"${sudo_cmd[@]}" apt-get update -qq
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup.sh: installing ${#missing[@]} packages: ${missing[*]}"
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
echo "setup.sh: done"
