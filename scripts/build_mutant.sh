#!/bin/sh
# build_mutant.sh NAME DIR: the core's sources in DIR with one mutation
# (tests/mutants/NAME.sed, applied to the file its first line names), for
# mk/mutants.mk to build into an armfw. Fails when the mutation changed
# nothing, so a mutant can never silently be the real firmware.
set -eu
name=$1; dir=$2
sed_file=tests/mutants/$name.sed
target=$(sed -n '1s/^# file: //p' "$sed_file")
[ -f "$target" ] || { echo "build_mutant: $sed_file: first line must be '# file: PATH', got '$target'" >&2; exit 2; }
rm -rf "$dir"; mkdir -p "$dir"
cp firmware/core/src/*.c firmware/core/src/*.h "$dir/"
sed -f "$sed_file" "$target" > "$dir/$(basename "$target")"
if cmp -s "$target" "$dir/$(basename "$target")"; then
    echo "build_mutant: $sed_file changed nothing in $target (the source moved on: fix the mutant)" >&2
    exit 2
fi
echo "mutant $name: $(diff "$target" "$dir/$(basename "$target")" | grep '^>' | head -1)"
