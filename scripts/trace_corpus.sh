#!/bin/sh
# Writes the JSONL trace, readable trace and record of every program with a
# scenario (spec/conformance, examples) into DIR, so that two builds can be
# compared byte for byte: `scripts/trace_corpus.sh RPL_BINARY DIR`.
set -eu
rpl=$1
out=$2
mkdir -p "$out"
for toml in spec/conformance/*.toml examples/*.toml; do
    prog=${toml%.toml}.rpl
    [ -f "$prog" ] || continue
    name=$(echo "${toml%.toml}" | tr / _)
    "$rpl" run "$prog" --scenario "$toml" --color never --trace "$out/$name.jsonl" \
        --record "$out/$name.rplrec" > "$out/$name.raw" 2>&1 || echo "exit $?" >> "$out/$name.raw"
    # The summary's wall-clock figures are the only thing that may differ.
    sed -E '/^… [0-9]+% \(/d; s/ in [0-9.]+ (s|ms|µs)\)/ in T)/; s/[0-9.]+x real time/Nx real time/' \
        "$out/$name.raw" > "$out/$name.txt"
    rm "$out/$name.raw"
done
ls "$out" | wc -l
