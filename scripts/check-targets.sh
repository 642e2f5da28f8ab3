#!/bin/sh
# check-targets.sh: every documented make target, alone, on a fresh clone of
# this checkout (its committed HEAD), so that a target that relies on another
# having run first (test-vcan on `make test`'s builds) fails here, not on a
# user's machine. Cheap: dry runs (`make -n`), and the one real build that the
# dry runs cannot vouch for, the prerequisites of test-vcan (the VM's own steps
# then need only what it makes: the host side of its pytest step runs here).
#
#   scripts/check-targets.sh          (CI: .ci/run; about 1-2 min)
#
# Checked on the clone:
#   * `make -n TARGET` succeeds for run, demo, test, test-fast, test-soak,
#     test-search, test-vcan, bench, fuzz, coverage, mutants, floatfree, doc-figures, protocol-doc,
#     screenshot, m4 (a target that does not exist is skipped with a line);
#   * test, test-fast and test-soak build everything test-builds builds;
#   * test-vcan's prerequisites (vcan-builds), built for real, are enough for
#     the guest's pytest step: tests/port/test_can_link.py -k socketcan passes
#     on the host (the vcan0 round trip skips there; the VM runs it).
# The clone's venv is this checkout's .venv (the packages are the same, and a
# second one would cost half a minute of uv per target): its stamp is made no older than the
# clone's pyproject.toml so that make does not reinstall it into the clone.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/armhil-targets.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail=0
say() { echo "check-targets: $*"; }
bad() { say "FAIL: $*"; fail=1; }

[ -x "$root/.venv/bin/python" ] || { say "no .venv here: run make first"; exit 2; }
git clone -q --no-hardlinks "$root" "$tmp/clone"
clone=$tmp/clone
ln -s "$root/.venv" "$clone/.venv"
touch -r "$root/.venv/.installed" "$clone/pyproject.toml"
say "fresh clone of $(git -C "$clone" log -1 --format='%h %s' | cut -c1-60) in $clone"

# what a target's dry run would build: the -o outputs of its commands
outputs() { grep -oE -- '-o [^ ]+' "$1" | sed 's/^-o //' | sort -u; }

for t in run demo test test-fast test-soak test-search test-vcan bench fuzz coverage mutants floatfree doc-figures \
         protocol-doc "screenshot RRD=build/x.rrd" m4; do
    name=${t%% *}
    # shellcheck disable=SC2086
    if make -C "$clone" -n $t > "$tmp/$name.n" 2> "$tmp/$name.err"; then
        say "ok   make -n $t ($(wc -l < "$tmp/$name.n") commands)"
    elif grep -q "No rule to make target '$name'" "$tmp/$name.err"; then
        say "skip $name: no such target in this checkout"
    else
        bad "make -n $t: $(tail -n 2 "$tmp/$name.err" | tr '\n' ' ')"
    fi
done

make -C "$clone" -n test-builds > "$tmp/test-builds.n"
outputs "$tmp/test-builds.n" > "$tmp/test-builds.o"
for t in test test-fast test-soak; do
    missing=$(outputs "$tmp/$t.n" | comm -13 - "$tmp/test-builds.o" | head -n 5 | tr '\n' ' ')
    if [ -n "$missing" ]; then bad "make $t does not build what the tests need: $missing"
    else say "ok   make $t builds test-builds' $(wc -l < "$tmp/test-builds.o") files"; fi
done

t0=$(date +%s)
if make -C "$clone" -s vcan-builds > "$tmp/vcan-builds.log" 2>&1; then
    say "ok   make vcan-builds alone ($(( $(date +%s) - t0 )) s)"
    if (cd "$clone" && env -u CI .venv/bin/python -m pytest -q -p no:cacheprovider \
            tests/port/test_can_link.py -k socketcan) > "$tmp/vcan-pytest.log" 2>&1; then
        say "ok   the guest's pytest step on the host: $(tail -n 1 "$tmp/vcan-pytest.log")"
    else
        bad "the guest's pytest step with only vcan-builds: $(tail -n 3 "$tmp/vcan-pytest.log" | tr '\n' ' ')"
    fi
else
    bad "make vcan-builds: $(tail -n 3 "$tmp/vcan-builds.log" | tr '\n' ' ')"
fi

[ $fail = 0 ] && say "all documented targets stand alone" || say "some targets do not stand alone"
exit $fail
