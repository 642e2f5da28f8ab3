/*
 * link_probe.c: test driver for firmware/port/linux's CAN link and codec
 * (built by mk/port.mk as build/port_probe and, sanitized, build/port_probe_asan).
 *
 *   port_probe link SPEC [--allow-real-network]
 *       opens the link; prints "open ok" or "open error: REASON" (exit 3);
 *       then reads commands from stdin, one per line, answering one line each:
 *         send ID FLAGS HEX [LEN]   -> "sent RC"   (ID hex, FLAGS decimal
 *                                     FW_CAN_FLAG_*, HEX payload or "-";
 *                                     LEN overrides the length, for RTR)
 *         recv TIMEOUT_US           -> "frame ID FLAGS LEN HEX" | "timeout"
 *                                      | "error RC"
 *         filter [ID MASK ...]      -> "filter RC" (fw_link_set_filter; hex)
 *         sendmany ID:FLAGS:HEX ... -> "sentmany FAILED" (fw_link_send_many,
 *                                     up to 6 frames, in order)
 *         quit
 *   port_probe decode
 *       each stdin line is a hex datagram; prints "frame ID FLAGS LEN HEX" or
 *       "reject RC" (fw_pycan_result_t)
 *   port_probe encode
 *       each stdin line is "ID FLAGS HEX [LEN] TIMESTAMP"; prints the hex
 *       datagram or "reject RC"
 * Hex is lower case, "-" for empty. Output is flushed after every line.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "can_link.h"
#include "pycan_msgpack.h"

#define LINE_MAX_LEN 20000

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Returns the byte count, or -1 for bad hex / too long. "-" is empty. */
static long parse_hex(const char *s, uint8_t *out, size_t cap)
{
    if (strcmp(s, "-") == 0) return 0;
    size_t n = strlen(s);
    if (n % 2u || n / 2u > cap) return -1;
    for (size_t i = 0; i < n / 2u; i++) {
        int hi = hexval(s[2 * i]), lo = hexval(s[2 * i + 1]);
        if (hi < 0 || lo < 0) return -1;
        out[i] = (uint8_t)(hi * 16 + lo);
    }
    return (long)(n / 2u);
}

static void print_hex(const uint8_t *p, size_t n)
{
    if (n == 0u) fputs("-", stdout);
    for (size_t i = 0; i < n; i++) printf("%02x", p[i]);
}

static void print_frame(const fw_can_frame_t *f)
{
    printf("frame %lx %u %u ", (unsigned long)f->id, (unsigned)f->flags, (unsigned)f->len);
    print_hex(f->data, (f->flags & FW_CAN_FLAG_REMOTE) ? 0u : f->len);
    putchar('\n');
}

/* "ID FLAGS HEX [LEN]" (tokens already split). */
static int parse_frame(char **tok, int ntok, fw_can_frame_t *f)
{
    if (ntok < 3) return -1;
    memset(f, 0, sizeof *f);
    char *end;
    f->id = (uint32_t)strtoul(tok[0], &end, 16);
    if (*end) return -1;
    f->flags = (uint8_t)strtoul(tok[1], &end, 10);
    if (*end) return -1;
    long n = parse_hex(tok[2], f->data, sizeof f->data);
    if (n < 0) return -1;
    f->len = (uint8_t)n;
    if (ntok >= 4) {
        f->len = (uint8_t)strtoul(tok[3], &end, 10);
        if (*end) return -1;
    }
    return 0;
}

static int split(char *line, char **tok, int max)
{
    int n = 0;
    for (char *t = strtok(line, " \t\r\n"); t && n < max; t = strtok(NULL, " \t\r\n"))
        tok[n++] = t;
    return n;
}

static int run_link(const char *spec, bool allow)
{
    char err[512];
    fw_can_link_t *link = fw_link_open(spec, allow, err, sizeof err);
    if (link == NULL) {
        printf("open error: %s\n", err);
        return 3;
    }
    printf("open ok\n");
    fflush(stdout);

    static char line[LINE_MAX_LEN];
    while (fgets(line, sizeof line, stdin)) {
        char *tok[8];
        int n = split(line, tok, 8);
        if (n == 0) continue;
        if (strcmp(tok[0], "quit") == 0) break;
        if (strcmp(tok[0], "send") == 0) {
            fw_can_frame_t f;
            if (parse_frame(tok + 1, n - 1, &f) != 0) printf("bad command\n");
            else printf("sent %d\n", fw_link_send(link, &f));
        } else if (strcmp(tok[0], "recv") == 0 && n == 2) {
            fw_can_frame_t f;
            int rc = fw_link_recv(link, &f, strtoll(tok[1], NULL, 10));
            if (rc == 1) print_frame(&f);
            else if (rc == 0) printf("timeout\n");
            else printf("error %d\n", rc);
        } else if (strcmp(tok[0], "filter") == 0 && n % 2 == 1) {
            fw_link_filter_t flt[4];
            int k = 0;
            for (int i = 1; i + 1 < n && k < 4; i += 2, k++) {
                flt[k].id = (uint32_t)strtoul(tok[i], NULL, 16);
                flt[k].mask = (uint32_t)strtoul(tok[i + 1], NULL, 16);
            }
            printf("filter %d\n", fw_link_set_filter(link, flt, (size_t)k));
        } else if (strcmp(tok[0], "sendmany") == 0 && n >= 2) {
            fw_can_frame_t frames[6];
            int k = 0, bad = 0;
            for (int i = 1; i < n && k < 6; i++) {
                char *part[3];
                char *save = NULL;
                part[0] = strtok_r(tok[i], ":", &save);
                part[1] = strtok_r(NULL, ":", &save);
                part[2] = strtok_r(NULL, ":", &save);
                if (part[2] == NULL || parse_frame(part, 3, &frames[k]) != 0) bad = 1;
                k++;
            }
            if (bad) printf("bad command\n");
            else printf("sentmany %zu\n", fw_link_send_many(link, frames, (size_t)k));
        } else if (strcmp(tok[0], "fd") == 0) {
            printf("fd %d\n", fw_link_fd(link));
        } else {
            printf("bad command\n");
        }
        fflush(stdout);
    }
    fw_link_close(link);
    return 0;
}

static int run_decode(void)
{
    static char line[LINE_MAX_LEN];
    static uint8_t buf[LINE_MAX_LEN / 2];
    while (fgets(line, sizeof line, stdin)) {
        line[strcspn(line, "\r\n")] = '\0';
        long n = parse_hex(line, buf, sizeof buf);
        if (n < 0) { printf("bad command\n"); fflush(stdout); continue; }
        /* Decode from an exact-size heap copy so ASan sees any over-read. */
        uint8_t *copy = malloc(n > 0 ? (size_t)n : 1u);
        if (copy == NULL) return 1;
        memcpy(copy, buf, (size_t)n);
        fw_can_frame_t f;
        int rc = fw_pycan_decode(copy, (size_t)n, &f);
        free(copy);
        if (rc == FW_PYCAN_OK) print_frame(&f);
        else printf("reject %d\n", rc);
        fflush(stdout);
    }
    return 0;
}

static int run_encode(void)
{
    static char line[LINE_MAX_LEN];
    while (fgets(line, sizeof line, stdin)) {
        char *tok[8];
        int n = split(line, tok, 8);
        fw_can_frame_t f;
        if (n < 4 || parse_frame(tok, n - 1, &f) != 0) {
            printf("bad command\n");
        } else {
            uint8_t out[FW_PYCAN_MAX_ENCODED];
            int rc = fw_pycan_encode(&f, strtod(tok[n - 1], NULL), out, sizeof out);
            if (rc < 0) printf("reject %d", rc);
            else print_hex(out, (size_t)rc);
            putchar('\n');
        }
        fflush(stdout);
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 3 && strcmp(argv[1], "link") == 0)
        return run_link(argv[2], argc >= 4 && strcmp(argv[3], "--allow-real-network") == 0);
    if (argc == 2 && strcmp(argv[1], "decode") == 0) return run_decode();
    if (argc == 2 && strcmp(argv[1], "encode") == 0) return run_encode();
    fprintf(stderr, "usage: port_probe link SPEC [--allow-real-network] | decode | encode\n");
    return 2;
}
