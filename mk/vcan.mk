# mk/vcan.mk: the real SocketCAN path, on a vcan0 in a small VM (for machines
# whose kernel has no SocketCAN; see README "The real vcan path (VM)").
#   make test-vcan   install what is missing (scripts/vcan-vm-setup.sh), boot a
#                    virtme-ng VM over the live filesystem (TCG, no KVM), make
#                    vcan0 in it and run scripts/vcan-vm-run.sh there: the
#                    socketcan link tests and a 2-goal demo on vcan0.
# The VM's whole console (kernel messages too) goes to build/vcan-vm.log, the
# terminal gets it without the kernel's lines. build/ is the only host directory
# the guest writes (its .run/ is build/vcan-run/). Slow (TCG), never timed:
# about 12 minutes here, plus about 1 minute of installs the first time.
VCAN_TIMEOUT ?= 3600
VCAN_MEMORY  ?= 4G
VCAN_CPUS    ?= 2
# VCAN_STARTUP_TIMEOUT=S: passed into the guest (which gets only what --exec
# says); its default is scripts/vcan-vm-run.sh's

.PHONY: test-vcan vcan-builds
# what the guest's steps use besides `all`: its pytest step runs
# tests/port/test_can_link.py, which needs the port's probes
vcan-builds: all port-probes

test-vcan: vcan-builds
	@set -u; t0=$$(date +%s); \
	kernel=$$(BIN=$(BIN) scripts/vcan-vm-setup.sh) && [ -n "$$kernel" ] \
	    || { echo "test-vcan: FAIL: set-up failed (scripts/vcan-vm-setup.sh)"; exit 1; }; \
	mkdir -p $(BUILD)/vcan-run .run; rm -f $(BUILD)/vcan-vm-result.txt $(BUILD)/vcan-vm.rc; \
	echo "test-vcan: booting $$kernel under TCG ($(VCAN_CPUS) CPUs, $(VCAN_MEMORY)); console in $(BUILD)/vcan-vm.log"; \
	{ PATH="$(CURDIR)/$(BIN):$$PATH" timeout -k 30 $(VCAN_TIMEOUT) $(BIN)/vng --disable-kvm --force-9p \
	    --run "$$kernel" --user root --cpus $(VCAN_CPUS) --memory $(VCAN_MEMORY) --verbose \
	    --rwdir="$(CURDIR)/$(BUILD)" --rwdir="$(CURDIR)/.run=$(CURDIR)/$(BUILD)/vcan-run" \
	    --exec 'ARMHIL_IN_VM=1 BIN=$(BIN) BUILD=$(BUILD) $(if $(VCAN_STARTUP_TIMEOUT),VCAN_STARTUP_TIMEOUT=$(VCAN_STARTUP_TIMEOUT) )scripts/vcan-vm-run.sh' </dev/null; \
	  echo $$? > $(BUILD)/vcan-vm.rc; } 2>&1 | tee $(BUILD)/vcan-vm.log \
	    | grep --line-buffered -v -E '^\[ *[0-9]+\.[0-9]+\] '; \
	rc=$$(cat $(BUILD)/vcan-vm.rc 2>/dev/null || echo 1); secs=$$(( $$(date +%s) - t0 )); \
	echo "test-vcan: ---------------------------------------------------------------"; \
	if [ -s $(BUILD)/vcan-vm-result.txt ]; then sed 's/^/test-vcan: /' $(BUILD)/vcan-vm-result.txt; \
	else echo "test-vcan: the VM reported nothing (exit code $$rc$$([ $$rc = 124 ] && echo ", timed out after $(VCAN_TIMEOUT) s")): see $(BUILD)/vcan-vm.log"; fi; \
	if [ "$$rc" = 0 ] && tail -n 1 $(BUILD)/vcan-vm-result.txt 2>/dev/null | grep -q ' 0 failed$$'; then \
	    echo "test-vcan: PASS ($$secs s wall)"; \
	else echo "test-vcan: FAIL ($$secs s wall; console log $(BUILD)/vcan-vm.log)"; exit 1; fi
