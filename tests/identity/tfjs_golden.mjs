// How the TF.js golden descriptors in test_identity_convert.cpp were made: the real
// face-api 1.7.15 (tfjs-core, CPU backend) on the synthetic images synthetic_rgb()
// draws. Not run by the tests (they must not need Node); run by hand:
//   npm pack @vladmandic/face-api@1.7.15 && tar xzf vladmandic-face-api-1.7.15.tgz
//   node tests/identity/tfjs_golden.mjs package .cache/face-api
// The bundle stubs out Node's `util` (it expects a browser); we hand it the real one.
import { createRequire } from 'module';
import fs from 'fs';
import path from 'path';
import os from 'os';

const [pkg, modelDir] = process.argv.slice(2);
globalThis.require = createRequire(import.meta.url);
const src = fs.readFileSync(path.join(pkg, 'dist/face-api.esm.js'), 'utf8')
  .replace('this.util=AR(),', 'this.util=globalThis.require("util"),');
const tmp = path.join(fs.mkdtempSync(path.join(os.tmpdir(), 'faceapi-')), 'face-api.mjs');
fs.writeFileSync(tmp, src);
const faceapi = await import(tmp);
const tf = faceapi.tf;
await tf.setBackend('cpu');
await tf.ready();

const manifest = JSON.parse(fs.readFileSync(path.join(modelDir, 'face_recognition_model-weights_manifest.json')));
const bin = fs.readFileSync(path.join(modelDir, manifest[0].paths[0]));
const net = new faceapi.FaceRecognitionNet();
net.loadFromWeightMap(tf.io.decodeWeights(bin.buffer.slice(bin.byteOffset, bin.byteOffset + bin.byteLength),
                                          manifest[0].weights));

for (const [h, w] of [[150, 150], [131, 173]]) {
  const data = new Int32Array(h * w * 3);
  for (let y = 0; y < h; y++)
    for (let x = 0; x < w; x++)
      for (let c = 0; c < 3; c++) data[(y * w + x) * 3 + c] = (x * 7 + y * 13 + c * 61 + ((x * y) % 17) * 5) % 256;
  const d = await net.computeFaceDescriptor(tf.tensor3d(data, [h, w, 3], 'int32'));
  console.log(`${h}x${w}: ` + Array.from(d).map((v) => v.toPrecision(9)).join(', '));
}
