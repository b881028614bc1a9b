# toolchain/vcan-vm.sh's choice of accelerator (label `vm`: they boot or fake a
# VM, so only the release run has them; CI's sanitizer builds skip the label).
# A writable /dev/kvm can come with a KVM that never boots a guest: the script
# uses KVM only after a probe boot printed its marker, else TCG.
if(NOT CMAKE_CROSSCOMPILING)
  set(vcan_vm ${PROJECT_SOURCE_DIR}/toolchain/vcan-vm.sh)
  # the probe's guest never prints (a broken KVM): the watchdog kills it, TCG is used
  add_test(NAME toolchain.vcan_vm_kvm_probe_fallback
           COMMAND env HC_VM_KVM_PROBE=fail HC_VM_KVM_PROBE_S=3
                   bash ${vcan_vm} --build-dir ${PROJECT_BINARY_DIR} --probe-only)
  set_tests_properties(toolchain.vcan_vm_kvm_probe_fallback PROPERTIES LABELS vm TIMEOUT 300 RESOURCE_LOCK vcan_vm
    PASS_REGULAR_EXPRESSION "accelerator: tcg \\(KVM probe failed, using TCG: a probe boot printed nothing in [0-9.]+ s \\(killed it")
  # the probe boots the real kernel (under TCG here) and sees its marker
  add_test(NAME toolchain.vcan_vm_kvm_probe_detects_boot
           COMMAND env HC_VM_KVM_PROBE=tcg HC_VM_KVM_PROBE_S=60
                   bash ${vcan_vm} --build-dir ${PROJECT_BINARY_DIR} --probe-only)
  set_tests_properties(toolchain.vcan_vm_kvm_probe_detects_boot PROPERTIES LABELS vm TIMEOUT 300 RESOURCE_LOCK vcan_vm
    PASS_REGULAR_EXPRESSION "KVM probe passed: a probe boot printed its marker in [0-9.]+ s")
endif()

# toolchain/haptic-coupling.service: systemd-analyze verify with the built programs in
# place of the installed ones, and each of its command lines accepted by them
# (toolchain/verify-unit.sh; skipped where this machine has no systemd-analyze).
if(NOT CMAKE_CROSSCOMPILING AND TARGET hc-bench AND TARGET hc-couple)
  add_test(NAME toolchain.systemd_unit
           COMMAND bash ${PROJECT_SOURCE_DIR}/toolchain/verify-unit.sh
                   $<TARGET_FILE_DIR:hc-couple> ${CMAKE_CURRENT_BINARY_DIR}/verify-unit)
  set_tests_properties(toolchain.systemd_unit PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()
