/*
 * fuzz/fuzz_pycan_msgpack.c: libFuzzer harness over the Linux port's
 * python-can udp_multicast codec (firmware/port/linux/pycan_msgpack.c):
 * every datagram a socket can deliver goes through fw_pycan_decode().
 *
 * Checks, besides "no crash, no UB, no out-of-bounds read" (the input is
 * copied to a buffer of exactly its size, so ASan sees any overread):
 *   - a rejected datagram leaves the frame untouched and returns one of the
 *     documented negative codes;
 *   - an accepted frame is one python-can accepts: id below 2^11 or 2^29,
 *     len <= 8 (<= 64 for FD), only known flags, no RTR with FD or error,
 *     unused payload bytes (and an RTR frame's payload) zero;
 *   - round trip: the accepted frame encodes (into exactly the bytes it
 *     needs; one byte less gives FW_PYCAN_E_NOSPACE and writes nothing
 *     beyond), and that datagram decodes to the same frame and re-encodes
 *     to the same bytes.
 * A failed check (TH_CHECK, tests/harness/check.h) prints what failed and aborts:
 * libFuzzer saves the input as an artefact.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "pycan_msgpack.h"
#include "harness/check.h"

static int same_frame(const fw_can_frame_t *a, const fw_can_frame_t *b)
{
    return a->id == b->id && a->len == b->len && a->flags == b->flags &&
           memcmp(a->data, b->data, sizeof a->data) == 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* exactly size bytes on the heap: ASan reports any read past the end */
    uint8_t *buf = malloc(size > 0u ? size : 1u);
    if (buf == NULL) {
        return 0;
    }
    if (size > 0u) {
        memcpy(buf, data, size);
    }
    fw_can_frame_t f, untouched;
    memset(&f, 0xA5, sizeof f);
    untouched = f;
    const int rc = fw_pycan_decode(buf, size, &f);
    free(buf);
    TH_CHECK(rc == FW_PYCAN_OK || (rc <= FW_PYCAN_E_TRUNCATED && rc >= FW_PYCAN_E_FORMAT),
              "decode returned %d", rc);
    TH_CHECK(fw_pycan_strerror(rc) != NULL, "no text for %d", rc);
    if (rc != FW_PYCAN_OK) {
        TH_CHECK(same_frame(&f, &untouched), "rejected (%d) but the frame was written", rc);
        return 0;
    }

    const unsigned known = FW_CAN_FLAG_EXTENDED | FW_CAN_FLAG_REMOTE | FW_CAN_FLAG_FD |
                           FW_CAN_FLAG_ERROR;
    const int ext = (f.flags & FW_CAN_FLAG_EXTENDED) != 0u;
    const int rtr = (f.flags & FW_CAN_FLAG_REMOTE) != 0u;
    const int fd = (f.flags & FW_CAN_FLAG_FD) != 0u;
    const int err = (f.flags & FW_CAN_FLAG_ERROR) != 0u;
    TH_CHECK((f.flags & ~known) == 0u, "flags 0x%x", f.flags);
    TH_CHECK(f.id < (ext ? 0x20000000u : 0x800u), "id 0x%x ext %d", f.id, ext);
    TH_CHECK(f.len <= (fd ? FW_CAN_MAX_LEN : 8u), "len %u fd %d", f.len, fd);
    TH_CHECK(!(rtr && (fd || err)), "flags 0x%x", f.flags);
    for (unsigned k = rtr ? 0u : f.len; k < FW_CAN_MAX_LEN; k++) {
        TH_CHECK(f.data[k] == 0u, "payload byte %u not zeroed (len %u, rtr %d)", k, f.len, rtr);
    }

    /* round trip */
    uint8_t enc[FW_PYCAN_MAX_ENCODED];
    const int n = fw_pycan_encode(&f, 0.0, enc, sizeof enc);
    TH_CHECK(n > 0 && (size_t)n <= FW_PYCAN_MAX_ENCODED, "encode of an accepted frame: %d", n);

    uint8_t *tight = malloc((size_t)n);
    TH_CHECK(tight != NULL, "malloc");
    TH_CHECK(fw_pycan_encode(&f, 0.0, tight, (size_t)n) == n, "encode into %d bytes", n);
    TH_CHECK(memcmp(tight, enc, (size_t)n) == 0, "encode is not deterministic");
    TH_CHECK(fw_pycan_encode(&f, 0.0, tight, (size_t)n - 1u) == FW_PYCAN_E_NOSPACE,
              "encode into %d bytes of %d", n - 1, n);
    free(tight);

    fw_can_frame_t g;
    memset(&g, 0x5A, sizeof g);
    const int rc2 = fw_pycan_decode(enc, (size_t)n, &g);
    TH_CHECK(rc2 == FW_PYCAN_OK, "re-decode of our own encoding: %d", rc2);
    TH_CHECK(same_frame(&f, &g), "round trip changed the frame: id 0x%x/0x%x len %u/%u "
              "flags %u/%u", f.id, g.id, f.len, g.len, f.flags, g.flags);
    uint8_t enc2[FW_PYCAN_MAX_ENCODED];
    const int n2 = fw_pycan_encode(&g, 0.0, enc2, sizeof enc2);
    TH_CHECK(n2 == n && memcmp(enc, enc2, (size_t)n) == 0, "re-encode differs");
    return 0;
}
