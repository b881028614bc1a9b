#!/usr/bin/env bash
# Runs the tests with a ctest label (default `socketcan`) where there is a CAN
# interface. Natively if this kernel has vcan (in a private network namespace
# with its own vcan0, or on an existing vcan0); else boots Debian's generic
# amd64 kernel under qemu, shares this machine's / read-only into it (9p + a
# tmpfs overlay), creates vcan0 (CAN FD, mtu 72) and vcan1 (classic, mtu 16)
# there and runs the same ctest command in the same build tree.
# Fails if ctest fails, if no test with the label ran, or if one was skipped.
#
#   bash toolchain/vcan-vm.sh [--build-dir DIR] [--label L] [--timeout S]
#                             [--vm | --native] [--probe-only] [-- extra ctest args]
#
#   --build-dir DIR  the configured, built tree (default: build/ of the repo)
#   --label L        the ctest label to run (default: socketcan)
#   --timeout S      kill the VM after S seconds (default: 600)
#   --vm             use the VM even where this kernel has vcan
#   --native         never use the VM (fail where there is no vcan)
#   --probe-only     choose the VM's accelerator (below), say which and why, exit
#
# The accelerator: a writable /dev/kvm is no proof that KVM works (on some
# hosts a KVM guest never prints a line and qemu dumps "KVM internal error"
# after a while). KVM is used only when a probe boot under it (the same kernel
# and initramfs, told to print a marker and power off) printed the marker within
# HC_VM_KVM_PROBE_S seconds (default 20; TCG boots in about 3 s); otherwise
# TCG. HC_VM_ACCEL=tcg|kvm skips the probe; HC_VM_KVM_PROBE=fail replaces the
# probe's guest by a silent process (tests the watchdog and the fallback),
# HC_VM_KVM_PROBE=tcg runs the probe boot under TCG (tests the detection).
#
# The kernel (apt-get download + dpkg -x, never installed), the modules it needs
# and the initramfs are cached in DIR/vcan-vm/; the kernel package is resolved
# from linux-image-amd64 on each run and fetched again only when it changes.
# Needs: qemu-system-x86, busybox-static, cpio, xz-utils, kmod, iproute2,
# can-utils (toolchain/setup.sh installs them) and apt's package lists.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=$repo/build
label=socketcan
timeout_s=600
mode=auto
probe_only=0
extra=()

while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build_dir=${2:?--build-dir needs a directory}; shift 2 ;;
    --label) label=${2:?--label needs a label}; shift 2 ;;
    --timeout) timeout_s=${2:?--timeout needs seconds}; shift 2 ;;
    --vm) mode=vm; shift ;;
    --native) mode=native; shift ;;
    --probe-only) probe_only=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h | --help) sed -n '2,33p' "$0"; exit 0 ;;
    *) echo "vcan-vm.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done

say() { echo "vcan-vm: $*"; }
die() { echo "vcan-vm: FAIL: $*" >&2; exit 1; }
now() { echo "${EPOCHREALTIME/,/.}"; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

[[ "$timeout_s" =~ ^[0-9]+$ ]] || die "--timeout wants whole seconds, got '$timeout_s'"
[ -f "$build_dir/CTestTestfile.cmake" ] ||
  die "$build_dir is not a configured build tree (no CTestTestfile.cmake): configure and build it first"
build_dir=$(cd "$build_dir" && pwd -P)
command -v ctest >/dev/null || die "ctest not found (toolchain/setup.sh installs cmake)"
cache=$build_dir/vcan-vm
mkdir -p "$cache"

ctest_cmd=(ctest --test-dir "$build_dir" -L "$label" --output-on-failure --no-tests=error "${extra[@]}")
t_start=$(now)

# check_ctest LOG RC: ctest passed, ran >= 1 test with the label, skipped none.
check_ctest() {
  local log=$1 rc=$2 summary total
  if grep -aq '^No tests were found' "$log"; then
    die "no $label tests ran: ctest found no test labelled '$label' in $build_dir"
  fi
  summary=$(grep -aoE '[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -n 1 || true)
  if [ "$rc" -ne 0 ]; then
    die "ctest -L $label exited with $rc${summary:+ ($summary)}"
  fi
  [ -n "$summary" ] || die "no ctest summary in the output: did ctest run?"
  total=${summary##* out of }
  [ "$total" -ge 1 ] || die "no $label tests ran ($summary)"
  if grep -aqE '^ *[0-9]+/[0-9]+ Test +#[0-9]+: .*\*\*\*(Skipped|Not Run)|^The following tests did not run' "$log"; then
    die "a $label test was skipped or did not run (a skip counts as a failure here)"
  fi
  say "ok: $summary (label $label)"
}

# ---------------------------------------------------------------- native run
probe_native() {
  local uns=(unshare -n)
  [ "$(id -u)" -eq 0 ] || uns=(unshare -rn)
  if [ "$(id -u)" -eq 0 ] && command -v modprobe >/dev/null; then
    modprobe -q vcan 2>/dev/null || true
  fi
  if command -v unshare >/dev/null &&
    "${uns[@]}" ip link add dev hcvcan-probe type vcan 2>/dev/null; then
    echo netns
  elif ip link show dev vcan0 >/dev/null 2>&1; then
    echo host
  else
    echo none
  fi
}

run_native() {
  local how=$1 log=$cache/native.log rc=0 t0
  t0=$(now)
  if [ "$how" = netns ]; then
    local uns=(unshare -n)
    [ "$(id -u)" -eq 0 ] || uns=(unshare -rn)
    say "this kernel has vcan: running '${ctest_cmd[*]}' in a private network namespace (vcan0 mtu 72, vcan1 mtu 16)"
    # shellcheck disable=SC2016 # expanded by the inner shell
    "${uns[@]}" bash -c 'set -e
      ip link set dev lo up
      ip link add dev vcan0 type vcan && ip link set dev vcan0 mtu 72 up
      ip link add dev vcan1 type vcan && ip link set dev vcan1 mtu 16 up
      exec "$@"' _ "${ctest_cmd[@]}" 2>&1 | tee "$log" || rc=${PIPESTATUS[0]}
  else
    say "vcan0 exists on this host: running '${ctest_cmd[*]}' on it"
    "${ctest_cmd[@]}" 2>&1 | tee "$log" || rc=${PIPESTATUS[0]}
  fi
  check_ctest "$log" "$rc"
  say "timings: tests $(secs "$t0" "$(now)") s (native)"
}

if [ "$mode" != vm ] && [ "$probe_only" -eq 0 ]; then
  how=$(probe_native)
  if [ "$how" != none ]; then
    run_native "$how"
    exit 0
  fi
  [ "$mode" != native ] || die "--native: this kernel has no vcan and there is no vcan0"
  say "this kernel has no vcan: running the $label tests in a qemu VM with Debian's kernel"
fi

# ---------------------------------------------------------------- the VM
for tool in qemu-system-x86_64 cpio xz gzip modinfo apt-get apt-cache dpkg flock; do
  command -v "$tool" >/dev/null || die "'$tool' not found: run toolchain/setup.sh"
done
busybox=/bin/busybox
if ! [ -x "$busybox" ] || ldd "$busybox" >/dev/null 2>&1; then
  die "$busybox is missing or not static: install busybox-static (toolchain/setup.sh)"
fi

exec 9>"$cache/lock"
flock 9 # one preparation/run per build tree at a time

# Modules to load in the guest, with their dependencies (from modinfo). The
# optional ones are loaded when this kernel has them.
mods_required=(can can_raw can_dev vcan virtio_pci 9pnet_virtio 9p overlay)
mods_optional=(can_bcm can_gw can_isotp vxcan)

# extract_vmlinux VMLINUZ OUT: the uncompressed ELF inside a bzImage (XZ payload),
# as the kernel's scripts/extract-vmlinux does; qemu boots it via PVH, faster.
extract_vmlinux() {
  local off
  while read -r off; do
    tail -c +"$((off + 1))" "$1" | xz -dc --single-stream >"$2" 2>/dev/null || true
    if [ "$(head -c 4 "$2" | od -An -tx1 | tr -d ' \n')" = 7f454c46 ]; then
      return 0
    fi
  done < <(LC_ALL=C grep -obUaP '\xfd7zXZ\x00' "$1" | cut -d: -f1)
  rm -f "$2"
  return 1
}

# resolve_kernel: "package=version" of the kernel linux-image-amd64 depends on now
# (one apt-cache call: each rebuilds apt's cache where it is not kept).
resolve_kernel() {
  apt-cache show --no-all-versions linux-image-amd64 2>/dev/null | awk '
    /^Depends:/ {
      sub(/^Depends: */, "")
      n = split($0, dep, / *, */)
      for (i = 1; i <= n; i++)
        if (match(dep[i], /^linux-image-[0-9][^ ]*/)) {
          pkg = substr(dep[i], 1, RLENGTH)
          if (match(dep[i], /\(= [^)]+\)/)) pkg = pkg "=" substr(dep[i], RSTART + 3, RLENGTH - 4)
          print pkg
          exit
        }
    }' || true
}

prepare_kernel() {
  local want kdir=$cache/kernel new=$cache/kernel.new lists=/var/lib/apt/lists
  # apt's answer cannot have changed if its lists have not (apt-cache is slow)
  if [ -f "$kdir/stamp" ] && [ -d "$lists" ] &&
    [ -z "$(find "$lists" -maxdepth 1 -name '*Packages*' -newer "$kdir/stamp" | head -n 1)" ]; then
    say "kernel: $(cat "$kdir/stamp") (cached, apt's lists unchanged since)"
    return 0
  fi
  want=$(resolve_kernel)
  if [ -z "$want" ] && [ ! -f "$kdir/stamp" ] && [ "$(id -u)" -eq 0 ]; then
    say "kernel: linux-image-amd64 unknown to apt, running apt-get update"
    apt-get update -qq || true
    want=$(resolve_kernel)
  fi
  if [ -z "$want" ]; then
    if [ -f "$kdir/stamp" ]; then
      say "kernel: cannot resolve linux-image-amd64 (no apt lists?), using the cached $(cat "$kdir/stamp")"
      return 0
    fi
    die "cannot resolve the kernel package from linux-image-amd64: run 'apt-get update' (toolchain/setup.sh)"
  fi
  if [ -f "$kdir/stamp" ] && [ "$(cat "$kdir/stamp")" = "$want" ]; then
    say "kernel: $want (cached)"
    return 0
  fi

  say "kernel: fetching $want (apt-get download + dpkg -x into $cache, not installed)"
  rm -rf "$new" "$cache/kernel.tmp"
  mkdir -p "$new/modules" "$cache/kernel.tmp"
  (cd "$cache/kernel.tmp" && apt-get download -q "$want") >"$cache/apt-download.log" 2>&1 ||
    {
      cat "$cache/apt-download.log" >&2
      rm -rf "$new" "$cache/kernel.tmp"
      if [ -f "$kdir/stamp" ]; then
        say "kernel: apt-get download $want failed, using the cached $(cat "$kdir/stamp")"
        return 0
      fi
      die "apt-get download $want failed"
    }
  local deb
  deb=$(ls "$cache"/kernel.tmp/*.deb)
  dpkg -x "$deb" "$cache/kernel.tmp/root"
  local root=$cache/kernel.tmp/root kver
  kver=$(ls "$root/lib/modules")
  [ "$(echo "$kver" | wc -l)" -eq 1 ] || die "expected one kernel in $deb, found: $kver"
  local vmlinuz=$root/boot/vmlinuz-$kver
  if extract_vmlinux "$vmlinuz" "$new/vmlinux"; then
    echo vmlinux >"$new/boot"
  else
    say "kernel: no ELF vmlinux found in $vmlinuz, booting the bzImage (slower)"
    cp "$vmlinuz" "$new/vmlinuz"
    echo vmlinuz >"$new/boot"
  fi

  # name -> .ko path; builtin modules need no loading. No modules.dep in the
  # .deb: the order comes from each module's `depends`.
  local mdir=$root/lib/modules/$kver f n
  declare -A ko=() builtin=() seen=()
  while IFS= read -r -d '' f; do
    n=${f##*/}
    n=${n%%.ko*}
    ko[${n//-/_}]=$f
  done < <(find "$mdir/kernel" \( -name '*.ko' -o -name '*.ko.xz' -o -name '*.ko.zst' \) -print0)
  if [ -f "$mdir/modules.builtin" ]; then
    while IFS= read -r f; do
      n=${f##*/}
      n=${n%%.ko*}
      builtin[${n//-/_}]=1
    done <"$mdir/modules.builtin"
  fi
  local order=()
  add_mod() { # add_mod NAME: NAME after its dependencies; 1 if there is no such module
    local m=${1//-/_} d
    [ -z "${seen[$m]:-}" ] || return 0
    seen[$m]=1
    [ -z "${builtin[$m]:-}" ] || return 0
    [ -n "${ko[$m]:-}" ] || return 1
    for d in $(modinfo -F depends "${ko[$m]}" | tr ',' ' '); do
      add_mod "$d" || die "module $m needs $d, which $deb does not have"
    done
    order+=("$m")
  }
  for n in "${mods_required[@]}"; do
    add_mod "$n" || die "$deb has no module $n"
  done
  for n in "${mods_optional[@]}"; do
    add_mod "$n" || say "kernel: no optional module $n, skipped"
  done
  for n in "${order[@]}"; do
    case "${ko[$n]}" in
      *.ko.xz) xz -dc "${ko[$n]}" >"$new/modules/$n.ko" ;;
      *.ko.zst) zstd -qdc "${ko[$n]}" >"$new/modules/$n.ko" ;;
      *) cp "${ko[$n]}" "$new/modules/$n.ko" ;;
    esac
  done
  printf '%s\n' "${order[@]}" >"$new/modules/order"
  echo "$kver" >"$new/kver"
  echo "$want" >"$new/stamp"
  rm -rf "$kdir" "$cache/kernel.tmp"
  mv "$new" "$kdir"
  say "kernel: $kver, modules: ${order[*]}"
}

# The guest's /init (busybox sh). /hc/run.sh and /hc/nonce come from a second
# cpio archive appended for each run.
init_script() {
  cat <<'EOF'
#!/bin/busybox sh
# /init of the vcan VM (written by toolchain/vcan-vm.sh)
/bin/busybox mount -t devtmpfs devtmpfs /dev
exec </dev/console >/dev/console 2>&1
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
nonce=$(cat /hc/nonce)
finish() {
  echo "HC-VCAN-VM-EXIT $nonce $1"
  poweroff -f
  sleep 10
}
if grep -q 'hc_probe=1' /proc/cmdline; then
  echo "HC-VCAN-VM-PROBE $nonce"
  poweroff -f
  sleep 10
fi
fail() {
  echo "vcan-vm guest: $*"
  finish 99
}
while read -r m; do
  insmod "/lib/hc-modules/$m.ko" || fail "insmod $m failed"
done </lib/hc-modules/order
ip link set dev lo up
{ ip link add dev vcan0 type vcan && ip link set dev vcan0 mtu 72 up; } || fail "cannot create vcan0"
{ ip link add dev vcan1 type vcan && ip link set dev vcan1 mtu 16 up; } || fail "cannot create vcan1"
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144,cache=loose hostroot /mnt/host ||
  fail "cannot mount the host's / over 9p"
mount -t tmpfs -o mode=0755 tmpfs /mnt/rw
mkdir -p /mnt/rw/upper /mnt/rw/work
mount -t overlay -o lowerdir=/mnt/host,upperdir=/mnt/rw/upper,workdir=/mnt/rw/work overlay /mnt/root ||
  fail "cannot mount the overlay on the host's /"
mount -t proc proc /mnt/root/proc
mount -t sysfs sysfs /mnt/root/sys
mount -t devtmpfs devtmpfs /mnt/root/dev
mkdir -p /mnt/root/dev/pts /mnt/root/dev/shm /mnt/root/run/hc-vcan-vm
mount -t devpts devpts /mnt/root/dev/pts
mount -t tmpfs tmpfs /mnt/root/dev/shm
ln -s /proc/self/fd /mnt/root/dev/fd
ln -s /proc/self/fd/0 /mnt/root/dev/stdin
ln -s /proc/self/fd/1 /mnt/root/dev/stdout
ln -s /proc/self/fd/2 /mnt/root/dev/stderr
cp /hc/run.sh /mnt/root/run/hc-vcan-vm/run.sh
echo "HC-VCAN-VM-READY $nonce (guest uptime $(cut -d' ' -f1 /proc/uptime) s)"
chroot /mnt/root /bin/bash /run/hc-vcan-vm/run.sh
rc=$?
echo "vcan-vm guest: ctest exited with $rc (guest uptime $(cut -d' ' -f1 /proc/uptime) s)"
finish $rc
EOF
}

prepare_initramfs() {
  local kdir=$cache/kernel out=$cache/initramfs.cpio.gz stamp st
  stamp=$( { init_script; cat "$kdir/stamp" "$kdir/modules/order"; sha256sum "$busybox"; } | sha256sum | cut -d' ' -f1)
  if [ -f "$out" ] && [ "$(cat "$out.stamp" 2>/dev/null)" = "$stamp" ]; then
    say "initramfs: cached"
    return 0
  fi
  st=$cache/initramfs.d
  rm -rf "$st"
  mkdir -p "$st"/{bin,dev,proc,sys,mnt/host,mnt/rw,mnt/root,lib/hc-modules,hc}
  cp "$busybox" "$st/bin/busybox"
  init_script >"$st/init"
  chmod 0755 "$st/init"
  cp "$kdir"/modules/* "$st/lib/hc-modules/"
  (cd "$st" && find . -print0 | LC_ALL=C sort -z | cpio --null -o -H newc --owner=0:0 --quiet) | gzip -1 >"$out.new"
  mv "$out.new" "$out"
  echo "$stamp" >"$out.stamp"
  rm -rf "$st"
  say "initramfs: built ($(du -k "$out" | cut -f1) KiB)"
}

t0=$(now)
prepare_kernel
prepare_initramfs
t_prep=$(secs "$t0" "$(now)")

# Per run: /hc/run.sh (the ctest command with the forwarded environment, run by
# the host's bash after chroot) and /hc/nonce, appended as a second archive.
run=$cache/run
rm -rf "$run"
mkdir -p "$run/cpio/hc"
nonce=$(od -An -N8 -tx1 /dev/urandom | tr -d ' \n')
echo "$nonce" >"$run/cpio/hc/nonce"
{
  echo '#!/bin/bash'
  echo '# written by toolchain/vcan-vm.sh for one run'
  echo 'export TERM=dumb' # the serial console is a tty: no colours in the log
  for v in PATH HOME $(compgen -e | grep '^HC_' || true); do
    [ -z "${!v+x}" ] || printf 'export %s=%q\n' "$v" "${!v}"
  done
  printf 'cd %q || exit 98\n' "$build_dir"
  printf '%q ' "${ctest_cmd[@]}"
  echo
} >"$run/cpio/hc/run.sh"
(cd "$run/cpio" && find . -print0 | cpio --null -o -H newc --owner=0:0 --quiet) | gzip -1 >"$run/run.cpio.gz"
cat "$cache/initramfs.cpio.gz" "$run/run.cpio.gz" >"$run/initrd"

kernel=$cache/kernel/$(cat "$cache/kernel/boot")
log=$run/serial.log
# qemu_cmd ACCEL CPU [extra kernel args]: the VM's command line
qemu_cmd() {
  qemu=(qemu-system-x86_64 -machine "pc,accel=$1" -cpu "$2" -smp 2 -m 1024
    -nodefaults -no-user-config -display none -monitor none -serial stdio -no-reboot
    -kernel "$kernel" -initrd "$run/initrd"
    -append "console=ttyS0 quiet loglevel=3 panic=-1 oops=panic mitigations=off${3:+ $3}"
    -fsdev "local,id=hostroot,path=/,security_model=none,readonly=on,multidevs=remap"
    -device "virtio-9p-pci,fsdev=hostroot,mount_tag=hostroot")
}

# probe_kvm: boots the VM once (under KVM, or as HC_VM_KVM_PROBE says) to a
# marker and powers it off; a watchdog kills it after HC_VM_KVM_PROBE_S s.
# Sets probe_ok (1/0) and probe_why.
probe_kvm() {
  local limit=${HC_VM_KVM_PROBE_S:-20} plog=$run/probe.log ppid t0 waited
  [[ "$limit" =~ ^[0-9]+$ ]] && [ "$limit" -ge 1 ] || die "HC_VM_KVM_PROBE_S wants whole seconds >= 1, got '$limit'"
  case "${HC_VM_KVM_PROBE:-}" in
    fail) qemu=(sleep 3600) ;; # a guest that never prints: what a broken KVM looks like
    tcg) qemu_cmd tcg max hc_probe=1 ;;
    '') qemu_cmd kvm host hc_probe=1 ;;
    *) die "HC_VM_KVM_PROBE must be fail, tcg or unset, got '$HC_VM_KVM_PROBE'" ;;
  esac
  t0=$(now)
  "${qemu[@]}" </dev/null >"$plog" 2>"$run/probe.qemu.log" &
  ppid=$!
  probe_ok=0
  while kill -0 "$ppid" 2>/dev/null; do
    if grep -aq "^HC-VCAN-VM-PROBE $nonce" "$plog"; then probe_ok=1; break; fi
    waited=$(secs "$t0" "$(now)")
    if [ "${waited%.*}" -ge "$limit" ]; then break; fi
    sleep 0.1
  done
  grep -aq "^HC-VCAN-VM-PROBE $nonce" "$plog" && probe_ok=1
  kill "$ppid" 2>/dev/null || true # ours, by PID; gone already after a clean poweroff
  wait "$ppid" 2>/dev/null || true
  waited=$(secs "$t0" "$(now)")
  if [ "$probe_ok" -eq 1 ]; then
    probe_why="a probe boot printed its marker in $waited s"
  elif [ -s "$plog" ] || [ -s "$run/probe.qemu.log" ]; then
    probe_why="a probe boot printed no marker in $waited s (qemu: $(tr -d '\r' <"$run/probe.qemu.log" | head -c 200 | tr '\n' ' '))"
  else
    probe_why="a probe boot printed nothing in $waited s (killed it, PID $ppid)"
  fi
}

choose_accel() {
  accel=tcg cpu=max
  case "${HC_VM_ACCEL:-auto}" in
    tcg) accel_why="HC_VM_ACCEL=tcg"; return ;;
    kvm) accel=kvm cpu=host accel_why="HC_VM_ACCEL=kvm (not probed)"; return ;;
    auto) ;;
    *) die "HC_VM_ACCEL must be tcg, kvm or auto, got '$HC_VM_ACCEL'" ;;
  esac
  if [ -z "${HC_VM_KVM_PROBE:-}" ] && [ ! -w /dev/kvm ]; then
    accel_why="no writable /dev/kvm"
    return
  fi
  probe_kvm
  if [ "$probe_ok" -eq 1 ]; then
    if [ -z "${HC_VM_KVM_PROBE:-}" ]; then accel=kvm cpu=host; fi
    accel_why="KVM probe passed: $probe_why"
  else
    accel_why="KVM probe failed, using TCG: $probe_why"
  fi
  if [ -n "${HC_VM_KVM_PROBE:-}" ]; then accel_why="$accel_why [HC_VM_KVM_PROBE=$HC_VM_KVM_PROBE: the probe was a test]"; fi
}

choose_accel
say "accelerator: $accel ($accel_why)"
[ "$probe_only" -eq 0 ] || exit 0
# hc_accel= tells the tests which CPU they run on (an emulated one is ~100x slower)
qemu_cmd "$accel" "$cpu" "hc_accel=$accel"

say "booting $(cat "$cache/kernel/kver") ($accel, timeout ${timeout_s} s); guest output follows"
t_boot=$(now)
"${qemu[@]}" </dev/null >"$log" 2>"$run/qemu.log" &
qpid=$!
tail -s 0.2 -n +1 -f --pid="$qpid" "$log" | tr -d '\r' &
tpid=$!
# interrupted: stop the VM we started (and only it)
trap '[ -z "$qpid" ] || kill "$qpid" 2>/dev/null || true' EXIT
trap 'exit 130' INT TERM
t_ready='' timed_out=0
while kill -0 "$qpid" 2>/dev/null; do
  if [ -z "$t_ready" ] && grep -aq "^HC-VCAN-VM-READY $nonce" "$log"; then
    t_ready=$(now)
  fi
  if [ "$(secs "$t_boot" "$(now)" | cut -d. -f1)" -ge "$timeout_s" ]; then
    timed_out=1
    kill "$qpid" 2>/dev/null || true
    break
  fi
  sleep 0.1
done
qrc=0
wait "$qpid" || qrc=$?
qpid_done=$qpid
qpid=
wait "$tpid" || true
t_end=$(now)
# no CRs, no colour escapes, for the parsing below
tr -d '\r' <"$log" | sed 's/\x1b\[[0-9;]*m//g' >"$run/serial.txt"

if [ -z "$t_ready" ] && grep -aq "^HC-VCAN-VM-READY $nonce" "$run/serial.txt"; then t_ready=$t_end; fi
marker=$(grep -a "^HC-VCAN-VM-EXIT $nonce " "$run/serial.txt" | tail -n 1 || true)
if [ -z "$marker" ]; then
  echo "---- last lines of the VM's serial log ($log)" >&2
  tail -n 40 "$run/serial.txt" >&2
  if [ -s "$run/qemu.log" ]; then
    echo "---- qemu's stderr ($run/qemu.log)" >&2
    tail -n 20 "$run/qemu.log" >&2
  fi
  if [ "$timed_out" -eq 1 ]; then
    die "the VM did not finish within ${timeout_s} s (killed qemu, PID $qpid_done)"
  fi
  die "the VM ended (qemu exit $qrc) without an exit marker"
fi
vm_rc=${marker##* }
[ "$vm_rc" != 99 ] || die "the VM could not set up CAN or the host's file system (see above)"

if [ -n "$t_ready" ]; then
  timings="kernel+initramfs prep $t_prep s, boot $(secs "$t_boot" "$t_ready") s, tests $(secs "$t_ready" "$t_end") s"
else
  timings="kernel+initramfs prep $t_prep s, boot+tests $(secs "$t_boot" "$t_end") s"
fi
say "timings: $timings, total $(secs "$t_start" "$(now)") s"
check_ctest "$run/serial.txt" "$vm_rc"
