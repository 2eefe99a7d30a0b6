#!/bin/bash
cd /work/main/.vmexp
B=/work/main/target/release
for tag in a b c d e; do
  if [ $tag = d ] || [ $tag = e ]; then pre="chrt -f 90 taskset -c 1"; else pre=""; fi
  $pre $B/vcan-sim --config sim-$tag.toml 2>sim-$tag.log &
  sp=$!
  sleep 2
  $B/rtobd --config $tag.toml --duration 15 > out-$tag.log 2>&1
  kill $sp; wait $sp
  echo "== $tag"; grep "loop summary" out-$tag.log | sed "s/\x1b\[[0-9;]*m//g"
done
