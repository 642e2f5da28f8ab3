# mk/checks.mk: checks of the core that are builds themselves.
#   make floatfree   no floating point in firmware/core: every source compiled
#                    with -mgeneral-regs-only (x86-64) and for Cortex-M4 soft
#                    float, and no object references a soft-float helper or
#                    libm (scripts/check_floatfree.sh; tests/core/test_floatfree.py
#                    runs the same script)
.PHONY: floatfree
floatfree: $(GEN_HDRS)
	CC="$(CC)" ARM_CC="$(ARM_CC)" ARM_MCU="$(ARM_MCU)" CORE_INC="$(CORE_INC)" WARN="$(WARN)" \
	    scripts/check_floatfree.sh
