#!/bin/sh
# Builds the Protocol 2.0 parser's libFuzzer target with clang (ASan + UBSan) and runs it:
#   tests/fuzz/run.sh [RUNS]     (default 10000000 executions; the corpus in build/fuzz/corpus)
set -eu
here=$(cd "$(dirname "$0")/../.." && pwd)
out="$here/build/fuzz"
mkdir -p "$out/corpus"
clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -I"$here" \
  "$here/hal/dynamixel/protocol.cpp" "$here/tests/fuzz/dynamixel_packet_fuzz.cpp" -o "$out/dynamixel_packet_fuzz"
# seeds: the e-Manual's status packets
printf '\377\377\375\000\001\010\000\125\000\246\000\000\000\214\300' > "$out/corpus/read_status"
printf '\377\377\375\000\001\007\000\125\000\006\004\046\145\135' > "$out/corpus/ping_status"
printf '\377\377\375\000\376\011\000\202\204\000\004\000\001\002\316\372' > "$out/corpus/sync_read"
exec "$out/dynamixel_packet_fuzz" -runs="${1:-10000000}" -max_len=512 "$out/corpus"
