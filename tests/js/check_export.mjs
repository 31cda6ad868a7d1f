// check_export.mjs: reads prtfarm's exported files with readers that are not prtfarm's and
// checks them against render's own per-vertex diffuse layer.
//   node check_export.mjs GLB PLY DIFFUSE.npy [TOL]
// The .glb goes through the Khronos glTF validator (no error allowed) and @gltf-transform/core;
// the .ply through three.js's PLYLoader, its conventions from PLY.json. From each, the diffuse
// light sum_j t_v[j] e_c[j] (e from the conventions' environment) is compared with DIFFUSE.npy
// (render --vertex-diffuse): the relative L2 error over every vertex and channel and the
// largest error over the largest value must both be below TOL (default 1e-5). Prints
// key=value lines; exits 0 when every check passes, 1 otherwise.
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';
import { NodeIO } from '@gltf-transform/core';
import { PLYLoader } from 'three/examples/jsm/loaders/PLYLoader.js';

const [glbPath, plyPath, npyPath, tolArg] = process.argv.slice(2);
const tol = tolArg ? Number(tolArg) : 1e-5;
let failed = 0;
const check = (ok, what) => {
  console.log(`${ok ? 'ok' : 'FAIL'}: ${what}`);
  if (!ok) failed++;
};

// A NumPy .npy of little-endian float32 (format 1.0), as render --vertex-diffuse writes it.
function readNpy(path) {
  const b = readFileSync(path);
  const hlen = b.readUInt16LE(8);
  const header = b.toString('latin1', 10, 10 + hlen);
  const shape = header.match(/'shape': \((\d+), (\d+)\)/).slice(1).map(Number);
  const data = new Float32Array(b.buffer.slice(b.byteOffset + 10 + hlen, b.byteOffset + b.length));
  return { shape, data };
}

// t_v of every vertex (n values each) from the attribute arrays of the slices.
function diffuseOf(t, n, V, env) {
  const out = new Float64Array(3 * V);
  for (let v = 0; v < V; v++)
    for (let c = 0; c < 3; c++) {
      let s = 0;
      for (let j = 0; j < n; j++) s += t[v * n + j] * env[c][j];
      out[3 * v + c] = s;
    }
  return out;
}

function compare(name, got, want) {
  let num = 0, den = 0, maxErr = 0, maxVal = 0;
  for (let i = 0; i < want.length; i++) {
    const e = got[i] - want[i];
    num += e * e;
    den += want[i] * want[i];
    maxErr = Math.max(maxErr, Math.abs(e));
    maxVal = Math.max(maxVal, Math.abs(want[i]));
  }
  const rel = Math.sqrt(num / den), relMax = maxErr / maxVal;
  console.log(`${name}_relerr=${rel.toExponential(3)} ${name}_maxerr_over_max=${relMax.toExponential(3)}`);
  check(rel < tol && relMax < tol, `${name}: diffuse from t_v . e matches render's to ${tol}`);
}

async function checkGlb(want) {
  const bytes = new Uint8Array(readFileSync(glbPath));
  const report = await validator.validateBytes(bytes, { maxIssues: 100 });
  const n = report.issues;
  console.log(`validator_errors=${n.numErrors} validator_warnings=${n.numWarnings} validator_infos=${n.numInfos}`);
  for (const m of n.messages.filter((m) => m.severity <= 1)) console.log(`  ${m.code} ${m.pointer ?? ''} ${m.message}`);
  check(n.numErrors === 0, 'glTF validator: no error');
  const doc = await new NodeIO().readBinary(bytes);
  const mesh = doc.getRoot().listMeshes()[0];
  const prt = mesh.getExtras().prt;
  const prim = mesh.listPrimitives()[0];
  const N = prt.coefficients_per_vertex, V = prim.getAttribute('POSITION').getCount();
  check(V === prt.vertices && V === want.shape[0], `glb: ${V} vertices`);
  const t = new Float32Array(V * N);
  prt.transfer.names.forEach((name, s) => {
    const a = prim.getAttribute(name).getArray();
    for (let v = 0; v < V; v++)
      for (let k = 0; k < 4 && 4 * s + k < N; k++) t[v * N + 4 * s + k] = a[4 * v + k];
  });
  compare('glb', diffuseOf(t, N, V, prt.environment.coefficients_rgb), want.data);
  return t;
}

function checkPly(want, tGlb) {
  const prt = JSON.parse(readFileSync(`${plyPath}.json`, 'utf8')).prt;
  const loader = new PLYLoader();
  loader.setCustomPropertyNameMapping({ prt_t: prt.transfer.names });
  const b = readFileSync(plyPath);
  const geom = loader.parse(b.buffer.slice(b.byteOffset, b.byteOffset + b.length));
  const V = geom.getAttribute('position').count, N = prt.coefficients_per_vertex;
  check(V === want.shape[0] && geom.getAttribute('prt_t').itemSize === N, `ply: ${V} vertices, ${N} values each`);
  const t = geom.getAttribute('prt_t').array;
  let same = t.length === tGlb.length;
  for (let i = 0; same && i < t.length; i++) same = t[i] === tGlb[i];
  check(same, 'ply: the same t_v as the glb, bit for bit');
  compare('ply', diffuseOf(t, N, V, prt.environment.coefficients_rgb), want.data);
}

const want = readNpy(npyPath);
const tGlb = await checkGlb(want);
checkPly(want, tGlb);
process.exit(failed ? 1 : 0);
