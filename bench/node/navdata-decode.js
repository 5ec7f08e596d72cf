// Times node-ar-drone's parseNavdata on the same full packet the Rust side decodes
// (written by `navdata_decode --write`), with the same method (calibrated batches,
// best of N rounds of 400 ms), and prints one JSON line.
//
//   node navdata-decode.js PACKET [ROUNDS]   (run from a folder with ar-drone installed)
'use strict';
const fs = require('fs');
const parseNavdata = require('ar-drone/lib/navdata/parseNavdata');

const capture = fs.readFileSync(process.argv[2]);
const rounds = Number(process.argv[3] || 5);
const roundNs = 400n * 1000000n;

let sink = 0;
const call = () => { sink += parseNavdata(capture).sequence; };

let batch = 1;
for (;;) {
  const start = process.hrtime.bigint();
  for (let i = 0; i < batch; i++) call();
  if (process.hrtime.bigint() - start >= 1000000n || batch >= 1 << 30) break;
  batch *= 2;
}
let best = Infinity;
for (let r = 0; r < rounds; r++) {
  const start = process.hrtime.bigint();
  let calls = 0;
  let elapsed = 0n;
  while ((elapsed = process.hrtime.bigint() - start) < roundNs) {
    for (let i = 0; i < batch; i++) call();
    calls += batch;
  }
  best = Math.min(best, Number(elapsed) / calls);
}
// Keep the results alive so the JIT cannot drop the calls.
if (sink === -1) console.error('unreachable');
console.log(JSON.stringify({ impl: 'node-ar-drone', ns_per_decode: Number(best.toFixed(1)), bytes: capture.length }));
