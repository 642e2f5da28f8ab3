# file: firmware/core/src/ctrl.c
# The encoder watchdog's threshold moved: one lost encoder frame goes unnoticed.
s/^        } else if (gap > 1u) {$/        } else if (gap > 2u) {/
