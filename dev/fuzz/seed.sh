#!/usr/bin/env bash
# Fills dev/fuzz/corpus/<target>/ with starting inputs: the shipped and
# the deliberately broken pipelines, one small valid file per reader (the
# first byte picks the reader, see mmpipe_fuzz_targets::READERS), and random
# bytes for the operators target.
set -euo pipefail
cd "$(dirname "$0")/../.."
corpus=dev/fuzz/corpus
mkdir -p "$corpus"/{pipeline,readers,operators}
cp pipelines/*.toml tests/pipelines/broken/*.toml "$corpus/pipeline/"
r="$corpus/readers"
printf '\x00\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x02\x00\x00\x00\x02\x08\x00\x00\x00\x00' > "$r/png"
printf '\x01P5\n3 2\n255\n\x00\x10\x20\x30\x40\x50' > "$r/pgm"
printf '\x02\xff\xd8\xff\xe0\x00\x10JFIF\x00' > "$r/jpg"
printf '\x03II*\x00\x08\x00\x00\x00' > "$r/tif"
printf "\x04\x93NUMPY\x01\x00\x76\x00{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3), }%*s\n\x01\x02\x03\x04\x05\x06" 58 '' > "$r/npy"
printf '\x06type octile\nheight 3\nwidth 4\nmap\n....\n.@T.\n....\n' > "$r/map"
printf '\x07version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t3.82842712\n' > "$r/scen"
printf '\x08image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n\x00P5\n3 2\n255\n\xfe\xfe\x00\xfe\xcd\xfe' > "$r/yaml"
for i in $(seq 1 16); do head -c $((64 * i)) /dev/urandom > "$corpus/operators/random-$i"; done
echo "seeded $corpus"
