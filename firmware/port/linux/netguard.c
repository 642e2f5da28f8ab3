/* netguard.c: see netguard.h. */
#include "netguard.h"

#include <errno.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <stdlib.h>
#include <string.h>

#define NETGUARD_MAX_IFS 64

static int cmp_name(const void *a, const void *b)
{
    return strcmp(*(const char *const *)a, *(const char *const *)b);
}

int fw_netguard_list_up(char *names, size_t names_len)
{
    struct ifaddrs *ifa_list = NULL;
    if (getifaddrs(&ifa_list) != 0) return errno ? -errno : -EIO;

    /* getifaddrs() gives one entry per address (and one AF_PACKET entry per
     * link, so interfaces without addresses are listed too): deduplicate. */
    const char *found[NETGUARD_MAX_IFS];
    int count = 0;
    int total = 0;
    for (const struct ifaddrs *ifa = ifa_list; ifa != NULL; ifa = ifa->ifa_next) {
        if (ifa->ifa_name == NULL) continue;
        if (!(ifa->ifa_flags & IFF_UP) || (ifa->ifa_flags & IFF_LOOPBACK)) continue;
        int dup = 0;
        for (int i = 0; i < count; i++)
            if (strcmp(found[i], ifa->ifa_name) == 0) { dup = 1; break; }
        if (dup) continue;
        if (count < NETGUARD_MAX_IFS) found[count++] = ifa->ifa_name;
        total++;
    }
    qsort(found, (size_t)count, sizeof found[0], cmp_name);

    if (names_len > 0u) {
        size_t pos = 0;
        names[0] = '\0';
        for (int i = 0; i < count; i++) {
            const char *sep = i ? ", " : "";
            size_t need = strlen(sep) + strlen(found[i]);
            if (pos + need + 1u > names_len) {
                if (names_len >= 4u) {
                    size_t at = pos + 4u <= names_len ? pos : names_len - 4u;
                    memcpy(names + at, "...", 4);
                }
                break;
            }
            memcpy(names + pos, sep, strlen(sep));
            memcpy(names + pos + strlen(sep), found[i], strlen(found[i]) + 1u);
            pos += need;
        }
    }
    freeifaddrs(ifa_list);
    return total;
}
