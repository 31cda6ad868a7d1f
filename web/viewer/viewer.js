// viewer.js: the page `prt-coordinator view` serves. It relights the mesh live from the baked
// occlusion coefficients c_v, as `render` does (METHOD.md section 7): L_v = A(e) c_v per vertex
// in a GPU pass into a float texture, then per pixel the interpolated light of the triangle's
// three vertices, diffuse = sum_j L_j d_l Y_j(n) and specular = sum_j L_j s_l Y_j(r), the
// composite kd albedo diffuse + ks specular and render's PNG tone map (docs/viewer.md).
// Conventions are sh.h's: w = (sin t cos p, sin t sin p, cos t), index j = l l + l + m, no
// Condon-Shortley phase; the map turns by R = Rz(yaw) Ry(pitch) Rx(roll) as --env-rotate.
'use strict';

const TEX_W = 4096; // width of the flat float textures (c_v, L_v)
const params = new URLSearchParams(location.search);
const token = params.get('token');

// ---- spherical harmonics (double precision) ------------------------------------------------

// Y_j(w) for j < (L+1)^2 into y (w unit), by the normalised Legendre recursion of sh.c.
function shEval(L, w, y) {
  const ct = w[2], st = Math.hypot(w[0], w[1]);
  const cp = st > 0 ? w[0] / st : 1, sp = st > 0 ? w[1] / st : 0;
  let pmm = 0.28209479177387814347, cm = 1, sm = 0;
  for (let m = 0; m <= L; m++) {
    if (m > 0) {
      pmm *= Math.sqrt((2 * m + 1) / (2 * m)) * st;
      const c = cm * cp - sm * sp;
      sm = sm * cp + cm * sp;
      cm = c;
    }
    const fc = m === 0 ? 1 : Math.SQRT2 * cm, fs = Math.SQRT2 * sm;
    let p1 = 0, p2 = 0;
    for (let l = m; l <= L; l++) {
      let p;
      if (l === m) p = pmm;
      else if (l === m + 1) p = Math.sqrt(2 * m + 3) * ct * pmm;
      else {
        const a = Math.sqrt((4 * l * l - 1) / (l * l - m * m));
        const b = Math.sqrt(((l - 1) * (l - 1) - m * m) / (4 * (l - 1) * (l - 1) - 1));
        p = a * (ct * p1 - b * p2);
      }
      y[l * l + l + m] = p * fc;
      if (m > 0) y[l * l + l - m] = p * fs;
      p2 = p1;
      p1 = p;
    }
  }
}

// The Gauss-Legendre product rule with n rings and k azimuths: directions and weights,
// exact for spherical polynomials of degree < min(2n, k).
function gaussProduct(n, k) {
  const dirs = [], weights = [];
  for (let i = 0; i < n; i++) {
    let x = Math.cos(Math.PI * (i + 0.75) / (n + 0.5)), dp = 1;
    for (let it = 0; it < 100; it++) {
      let p0 = 1, p1 = x;
      for (let j = 2; j <= n; j++) [p0, p1] = [p1, ((2 * j - 1) * x * p1 - (j - 1) * p0) / j];
      if (n === 1) p0 = 1, p1 = x;
      dp = n * (x * p1 - p0) / (x * x - 1);
      const dx = p1 / dp;
      x -= dx;
      if (Math.abs(dx) < 1e-16) break;
    }
    const w = 2 / ((1 - x * x) * dp * dp) * (2 * Math.PI / k), s = Math.sqrt(1 - x * x);
    for (let a = 0; a < k; a++) {
      const p = 2 * Math.PI * (a + 0.5) / k;
      dirs.push([s * Math.cos(p), s * Math.sin(p), x]);
      weights.push(w);
    }
  }
  return {dirs, weights};
}

// R = Rz(yaw) Ry(pitch) Rx(roll), degrees, row-major (envmap.h).
function rotationMatrix(ypr) {
  const [a, b, c] = ypr.map(d => d * Math.PI / 180);
  const ca = Math.cos(a), sa = Math.sin(a), cb = Math.cos(b), sb = Math.sin(b);
  const cc = Math.cos(c), sc = Math.sin(c);
  return [ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc,
          sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc,
          -sb, cb * sc, cb * cc];
}

// The map's coefficients turned by R band by band, e'_l = D^l(R) e_l with
// D^l_{m m'} = integral Y_lm(w) Y_lm'(R^T w) dw by the product rule exact to degree 2L
// (sh_rotate.h). e: 3 N values channel-major; returns the same layout.
function rotateCoeffs(L, e, R) {
  const N = (L + 1) * (L + 1), q = gaussProduct(L + 1, 2 * L + 1), out = new Float64Array(3 * N);
  const y = new Float64Array(N), yr = new Float64Array(N);
  const D = []; // D[l]: (2l+1)^2 row-major
  for (let l = 0; l <= L; l++) D.push(new Float64Array((2 * l + 1) * (2 * l + 1)));
  q.dirs.forEach((w, s) => {
    const rt = [R[0] * w[0] + R[3] * w[1] + R[6] * w[2], R[1] * w[0] + R[4] * w[1] + R[7] * w[2],
                R[2] * w[0] + R[5] * w[1] + R[8] * w[2]];
    shEval(L, w, y);
    shEval(L, rt, yr);
    for (let l = 0, n = 1; l <= L; l++, n += 2)
      for (let a = 0; a < n; a++)
        for (let b = 0; b < n; b++) D[l][a * n + b] += q.weights[s] * y[l * l + a] * yr[l * l + b];
  });
  for (let c = 0; c < 3; c++)
    for (let l = 0, n = 1; l <= L; l++, n += 2)
      for (let a = 0; a < n; a++) {
        let sum = 0;
        for (let b = 0; b < n; b++) sum += D[l][a * n + b] * e[c * N + l * l + b];
        out[c * N + l * l + a] = sum;
      }
  return out;
}

// A(e) of degree L: A_c[j][i] = sum_k G(i,j,k) e_c,k = integral E_c Y_j Y_i dw (j < N,
// i < NK = (2L+1)^2), by the product rule exact to degree 4L; 0 where G is (deg i > deg j + L).
// Packed for the relight pass: row c * 4G + j, texel k holds i = 4k .. 4k+3.
function relightMatrix(L, e, cache) {
  const N = (L + 1) * (L + 1), K = 2 * L, NK = (K + 1) * (K + 1);
  const G = Math.ceil(N / 4), QL = Math.ceil(NK / 4), rowLen = 4 * QL;
  if (!cache.rule || cache.L !== L) {
    const q = gaussProduct(2 * L + 1, 4 * L + 2), Y = new Float64Array(q.dirs.length * NK);
    const y = new Float64Array(NK);
    q.dirs.forEach((w, s) => { shEval(K, w, y); Y.set(y, s * NK); });
    cache.rule = q; cache.Y = Y; cache.L = L;
  }
  const q = cache.rule, Y = cache.Y, S = q.dirs.length;
  const A = new Float64Array(3 * 4 * G * rowLen), ew = new Float64Array(3);
  for (let s = 0; s < S; s++) {
    const ys = s * NK;
    for (let c = 0; c < 3; c++) {
      let E = 0;
      for (let k = 0; k < N; k++) E += e[c * N + k] * Y[ys + k];
      ew[c] = E * q.weights[s];
    }
    for (let j = 0, l = 0; j < N; j++) {
      if (j >= (l + 1) * (l + 1)) l++;
      const reach = Math.min(NK, (l + L + 1) * (l + L + 1)), yj = Y[ys + j];
      for (let c = 0; c < 3; c++) {
        const f = ew[c] * yj, row = (c * 4 * G + j) * rowLen;
        for (let i = 0; i < reach; i++) A[row + i] += f * Y[ys + i];
      }
    }
  }
  return {data: new Float32Array(A), width: QL, height: 3 * 4 * G};
}

// The scaled zonal factors sqrt(4 pi/(2l+1)) g_l of max(0, x)^s for l <= L (shade.h, zonal.h):
// with g_l = 2 pi sqrt((2l+1)/(4 pi)) integral_0^1 x^s P_l(x) dx the factor is
// 2 pi integral_0^1 x^s P_l(x) dx, here by Gauss-Legendre on [0, 1] (exact for whole s <= 100).
function zonalFactors(L, s) {
  const n = Math.max(64, L + 8), out = new Float32Array(L + 1), q = gaussProduct(n, 1);
  const acc = new Float64Array(L + 1);
  for (let r = 0; r < n; r++) {
    const x = 0.5 * (q.dirs[r][2] + 1), w = 0.5 * q.weights[r] / (2 * Math.PI), xs = Math.pow(x, s);
    let prev = 1, p = x;
    for (let l = 0; l <= L; l++) {
      const P = l === 0 ? 1 : l === 1 ? x : ((2 * l - 1) * x * p - (l - 1) * prev) / l;
      if (l >= 2) { prev = p; p = P; }
      acc[l] += 2 * Math.PI * w * xs * P;
    }
  }
  acc.forEach((a, l) => { out[l] = a; });
  return out;
}

// ---- WebGL ---------------------------------------------------------------------------------

function compile(gl, vsrc, fsrc) {
  const prog = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vsrc], [gl.FRAGMENT_SHADER, fsrc]]) {
    const sh = gl.createShader(type);
    gl.shaderSource(sh, src);
    gl.compileShader(sh);
    if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(sh));
    gl.attachShader(prog, sh);
  }
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error('program: ' + gl.getProgramInfoLog(prog));
  return prog;
}

function floatTexture(gl, width, height, data, format) {
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  const [ifmt, fmt] = format === 'rgb16f' ? [gl.RGB16F, gl.RGB] : [gl.RGBA32F, gl.RGBA];
  gl.texImage2D(gl.TEXTURE_2D, 0, ifmt, width, height, 0, fmt, gl.FLOAT, data);
  const filter = format === 'rgb16f' ? gl.LINEAR : gl.NEAREST;
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, format === 'rgb16f' ? gl.REPEAT : gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return t;
}

const FULLSCREEN_VS = `#version 300 es
out vec2 ndc;
void main() {
  vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
  ndc = p;
  gl_Position = vec4(p, 0.0, 1.0);
}`;

// L_v = A c_v for one plane of the light target (channel c, coefficients 4g .. 4g+3): one
// output texel a vertex. The plane's 4 rows of A are uniforms (one fetch a step, of c_v),
// or, when they pass the uniform limit, rows of a texture.
function relightFS(QL, aInTexture) {
  return `#version 300 es
precision highp float; precision highp int;
#define QL ${QL}
uniform highp sampler2D C;
uniform int tpvC, vpr, V, row0;
${aInTexture ? 'uniform highp sampler2D A;\nuniform int arow0;\n#define AROW(r, k) texelFetch(A, ivec2(k, arow0 + r), 0)'
             : 'uniform vec4 Arows[4 * QL];\n#define AROW(r, k) Arows[(r) * QL + (k)]'}
out vec4 o;
void main() {
  int v = (int(gl_FragCoord.y) - row0) * ${TEX_W} + int(gl_FragCoord.x);
  if (v >= V) { o = vec4(0.0); return; }
  int row = v / vpr, col = (v - row * vpr) * tpvC;
  vec4 s = vec4(0.0);
  for (int k = 0; k < QL; k++) {
    vec4 cv = texelFetch(C, ivec2(col + k, row), 0);
    s += vec4(dot(AROW(0, k), cv), dot(AROW(1, k), cv), dot(AROW(2, k), cv), dot(AROW(3, k), cv));
  }
  o = s;
}`;
}

const TONEMAP = `
uniform float exposure;
vec3 tonemap(vec3 v) { // prt_tonemap_srgb8: clamp to [0, 1], the sRGB curve
  v = clamp(v * exposure, 0.0, 1.0);
  return mix(1.055 * pow(v, vec3(1.0 / 2.4)) - 0.055, 12.92 * v, lessThanEqual(v, vec3(0.0031308)));
}`;

const BACKGROUND_FS = `#version 300 es
precision highp float;
in vec2 ndc;
uniform vec3 camF, camR, camU, flat_colour;
uniform vec2 tanHalf;
uniform mat3 mapRt; // R^T: world to the unturned map
uniform bool useMap;
uniform sampler2D envTex;
out vec4 o;
${TONEMAP}
void main() {
  vec3 d = normalize(camF + ndc.x * tanHalf.x * camR + ndc.y * tanHalf.y * camU);
  vec3 m = mapRt * d;
  float u = (3.14159265358979 - atan(m.y, m.x)) / 6.28318530717959;
  float t = acos(clamp(m.z, -1.0, 1.0)) / 3.14159265358979;
  vec3 c = useMap ? texture(envTex, vec2(u, t)).rgb : flat_colour;
  o = vec4(tonemap(c), 1.0);
}`;

const MESH_VS = `#version 300 es
in vec3 pos, nrm, bary;
in uvec3 ids;
uniform mat4 viewProj;
out vec3 vPos, vNrm, vBary;
flat out uvec3 vIds;
void main() {
  vPos = pos; vNrm = nrm; vBary = bary; vIds = ids;
  gl_Position = viewProj * vec4(pos, 1.0);
}`;

function meshFS(L) {
  const N = (L + 1) * (L + 1), G = Math.ceil(N / 4);
  return `#version 300 es
precision highp float; precision highp int;
#define LL ${L}
#define N4 ${4 * G}
#define G ${G}
in vec3 vPos, vNrm, vBary;
flat in uvec3 vIds;
uniform highp sampler2D Ltex, Etex;
uniform bool shadows;
uniform vec3 eye, albedo;
uniform float kd, ks;
uniform float dl[LL + 1];
uniform float sl[LL + 1];
out vec4 o;
${TONEMAP}
void shEval(vec3 w, out float y[N4]) {
  for (int j = 0; j < N4; j++) y[j] = 0.0;
  float ct = w.z, st = length(w.xy);
  float cp = st > 0.0 ? w.x / st : 1.0, sp = st > 0.0 ? w.y / st : 0.0;
  float pmm = 0.28209479177387814, cm = 1.0, sm = 0.0;
  for (int m = 0; m <= LL; m++) {
    float fm = float(m);
    if (m > 0) {
      pmm *= sqrt((2.0 * fm + 1.0) / (2.0 * fm)) * st;
      float c = cm * cp - sm * sp;
      sm = sm * cp + cm * sp;
      cm = c;
    }
    float fc = m == 0 ? 1.0 : 1.41421356237 * cm, fs = 1.41421356237 * sm, p1 = 0.0, p2 = 0.0;
    for (int l = m; l <= LL; l++) {
      float fl = float(l), p;
      if (l == m) p = pmm;
      else if (l == m + 1) p = sqrt(2.0 * fm + 3.0) * ct * pmm;
      else p = sqrt((4.0 * fl * fl - 1.0) / (fl * fl - fm * fm)) *
               (ct * p1 - sqrt(((fl - 1.0) * (fl - 1.0) - fm * fm) / (4.0 * (fl - 1.0) * (fl - 1.0) - 1.0)) * p2);
      y[l * l + l + m] = p * fc;
      if (m > 0) y[l * l + l - m] = p * fs;
      p2 = p1; p1 = p;
    }
  }
}
uniform int planeRows; // rows a plane of the light target
ivec2 at(uint v) { return ivec2(int(v) % ${TEX_W}, int(v) / ${TEX_W}); } // v's texel in plane 0
void main() {
  vec3 n = vNrm;
  if (length(n) < 1e-12) n = cross(dFdx(vPos), dFdy(vPos));
  n = normalize(n);
  vec3 d = normalize(vPos - eye), r = d - 2.0 * dot(d, n) * n;
  float yn[N4], yr[N4];
  shEval(n, yn);
  shEval(r, yr);
  for (int l = 0; l <= LL; l++)
    for (int j = l * l; j < (l + 1) * (l + 1); j++) { yn[j] *= dl[l]; yr[j] *= sl[l]; }
  vec3 dif = vec3(0.0), spe = vec3(0.0);
  ivec2 a0 = at(vIds.x), a1 = at(vIds.y), a2 = at(vIds.z);
  for (int c = 0; c < 3; c++)
    for (int g = 0; g < G; g++) {
      int k = c * G + g;
      ivec2 dk = ivec2(0, k * planeRows);
      vec4 L = shadows ? vBary.x * texelFetch(Ltex, a0 + dk, 0) + vBary.y * texelFetch(Ltex, a1 + dk, 0) +
                         vBary.z * texelFetch(Ltex, a2 + dk, 0)
                       : texelFetch(Etex, ivec2(k, 0), 0);
      vec4 wd = vec4(yn[4 * g], yn[4 * g + 1], yn[4 * g + 2], yn[4 * g + 3]);
      vec4 ws = vec4(yr[4 * g], yr[4 * g + 1], yr[4 * g + 2], yr[4 * g + 3]);
      dif[c] += dot(L, wd);
      spe[c] += dot(L, ws);
    }
  o = vec4(tonemap(kd * albedo * dif + ks * spe), 1.0);
}`;
}

// ---- the viewer ----------------------------------------------------------------------------

function url(path) { return token ? path + '?token=' + encodeURIComponent(token) : path; }

async function fetchBytes(path) {
  const r = await fetch(url(path));
  if (!r.ok) throw new Error(path + ': HTTP ' + r.status);
  return r.arrayBuffer();
}

function vec(name, n, fallback) {
  const s = params.get(name);
  if (s === null) return fallback;
  const v = s.split(',').map(Number);
  if (v.length !== n || v.some(x => !isFinite(x))) throw new Error(name + '=' + s + ': needs ' + n + ' numbers');
  return v;
}

function num(name, fallback) {
  const s = params.get(name);
  if (s === null) return fallback;
  const v = Number(s);
  if (!isFinite(v)) throw new Error(name + '=' + s + ' is not a number');
  return v;
}

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = a => { const l = Math.hypot(a[0], a[1], a[2]); return [a[0] / l, a[1] / l, a[2] / l]; };

class Viewer {
  constructor(canvas, manifest, data) {
    this.canvas = canvas;
    this.m = manifest;
    const gl = canvas.getContext('webgl2', {antialias: false, preserveDrawingBuffer: true});
    if (!gl) throw new Error('this browser gives no WebGL2 context');
    if (!gl.getExtension('EXT_color_buffer_float')) throw new Error('no EXT_color_buffer_float: float render targets are needed');
    this.gl = gl;
    this.mapCache = {};
    this.relightCache = {};
    this.maps = data.maps;
    this.setupMesh(data);
    this.setupCoeffs(data.coeffs);
    this.coeffs = data.coeffs;
    this.envTextures = data.maps.map(mp => floatTexture(gl, mp.pw, mp.ph, mp.preview, 'rgb16f'));
    this.bgProg = compile(gl, FULLSCREEN_VS, BACKGROUND_FS);
    this.relightProgs = {};
    this.maxUniformVectors = gl.getParameter(gl.MAX_FRAGMENT_UNIFORM_VECTORS);
    this.progs = {};
    this.s = {map: 0, degree: manifest.degree, kd: 1, ks: 0.5, shininess: 10, albedo: [0.8, 0.8, 0.8],
              shadows: true, useMap: true, flat: [0, 0, 0], exposure: 0, ypr: [0, 0, 0]};
    const lo = manifest.bounds[0], hi = manifest.bounds[1];
    this.centre = [0, 1, 2].map(i => 0.5 * (lo[i] + hi[i]));
    this.radius = 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    this.cam = {fov: 40, at: this.centre.slice(), up: [0, 1, 0]};
    const hfov = Math.atan(Math.tan(this.cam.fov * Math.PI / 360) * canvas.width / canvas.height);
    const dist = this.radius / Math.sin(Math.min(this.cam.fov * Math.PI / 360, hfov));
    this.cam.eye = [this.centre[0], this.centre[1], this.centre[2] + dist];
    this.lightDirty = true;
    this.times = {relight: [], frame: []};
  }

  setupMesh(data) {
    const gl = this.gl, T = this.m.triangles, P = data.positions, Nn = data.normals, I = data.indices;
    const f = new Float32Array(T * 3 * 9), u = new Uint32Array(T * 3 * 3);
    for (let t = 0; t < T; t++)
      for (let a = 0; a < 3; a++) {
        const v = I[3 * t + a], o = (3 * t + a) * 9;
        for (let c = 0; c < 3; c++) {
          f[o + c] = P[3 * v + c];
          f[o + 3 + c] = Nn[3 * v + c];
          f[o + 6 + c] = a === c ? 1 : 0;
          u[(3 * t + a) * 3 + c] = I[3 * t + c];
        }
      }
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    const fb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, fb);
    gl.bufferData(gl.ARRAY_BUFFER, f, gl.STATIC_DRAW);
    for (let k = 0; k < 3; k++) {
      gl.enableVertexAttribArray(k);
      gl.vertexAttribPointer(k, 3, gl.FLOAT, false, 36, 12 * k);
    }
    const ub = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, ub);
    gl.bufferData(gl.ARRAY_BUFFER, u, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(3);
    gl.vertexAttribIPointer(3, 3, gl.UNSIGNED_INT, 12, 0);
    gl.bindVertexArray(null);
  }

  // c_v in a float texture, each vertex's row of tpvC texels within one texture row (vpr
  // vertices a row), so the relight pass steps along a row without dividing.
  setupCoeffs(coeffs) {
    const gl = this.gl, V = this.m.vertices, NK = this.m.coeff_stride;
    this.tpvC = Math.ceil(NK / 4);
    this.vpr = Math.floor(TEX_W / this.tpvC);
    const width = this.vpr * this.tpvC, rows = Math.ceil(V / this.vpr);
    if (rows > gl.getParameter(gl.MAX_TEXTURE_SIZE)) throw new Error('too many vertices for one texture');
    const padded = new Float32Array(rows * width * 4);
    for (let v = 0; v < V; v++)
      padded.set(coeffs.subarray(v * NK, (v + 1) * NK), (Math.floor(v / this.vpr) * width + (v % this.vpr) * this.tpvC) * 4);
    this.cTex = floatTexture(gl, width, rows, padded);
  }

  // The shading program of degree L (built once a degree).
  meshProg(L) {
    if (!this.progs[L]) {
      const gl = this.gl, p = compile(this.gl, MESH_VS, meshFS(L));
      ['pos', 'nrm', 'bary', 'ids'].forEach((name, k) => gl.bindAttribLocation(p, k, name));
      gl.linkProgram(p);
      this.progs[L] = p;
    }
    return this.progs[L];
  }

  // The light target of degree L: 3G planes (channel, group of 4 coefficients) of RP whole
  // rows each, texel v of a plane for vertex v.
  lightTarget(L) {
    const G = Math.ceil((L + 1) * (L + 1) / 4);
    if (this.target && this.target.L === L) return this.target;
    const gl = this.gl, RP = Math.ceil(this.m.vertices / TEX_W), rows = 3 * G * RP;
    if (this.target) { gl.deleteTexture(this.target.tex); gl.deleteFramebuffer(this.target.fb); }
    const tex = floatTexture(gl, TEX_W, rows, null), fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
    if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) throw new Error('float framebuffer incomplete');
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.target = {L, G, RP, rows, tex, fb};
    return this.target;
  }

  // The relight program for QL texels of c (A in uniforms when its rows fit).
  relightProg(QL) {
    if (!this.relightProgs[QL]) {
      const inTexture = 4 * QL + 16 > this.maxUniformVectors;
      this.relightProgs[QL] = {prog: compile(this.gl, FULLSCREEN_VS, relightFS(QL, inTexture)), inTexture};
    }
    return this.relightProgs[QL];
  }

  // The map's coefficients at degree L (the prefix of the served degree), turned.
  turnedCoeffs(L) {
    const e = this.maps[this.s.map].coeffs, Nb = (this.m.degree + 1) ** 2, N = (L + 1) ** 2;
    const pre = new Float64Array(3 * N);
    for (let c = 0; c < 3; c++) pre.set(e.subarray(c * Nb, c * Nb + N), c * N);
    return rotateCoeffs(L, pre, rotationMatrix(this.s.ypr));
  }

  // L_v = A(e) c_v of every vertex into the light target; returns the milliseconds.
  // The turned map, A(e) and the unshadowed light of the current degree.
  relightInputs() {
    const gl = this.gl, L = this.s.degree, tg = this.lightTarget(L);
    const e = this.turnedCoeffs(L), N = (L + 1) ** 2;
    const A = relightMatrix(L, e, this.relightCache);
    const ePad = new Float32Array(3 * tg.G * 4); // the unshadowed light: L_v = e
    for (let c = 0; c < 3; c++) ePad.set(e.subarray(c * N, (c + 1) * N), c * tg.G * 4);
    if (this.eTex) gl.deleteTexture(this.eTex);
    this.eTex = floatTexture(gl, 3 * tg.G, 1, ePad);
    return {L, N, tg, A};
  }

  // L_v = A(e) c_v of every vertex into the light target, by the GPU pass or (relight=workers)
  // by worker threads; resolves to the milliseconds.
  async relight() {
    const t0 = performance.now(), inputs = this.relightInputs();
    if (this.workers) await this.relightWorkers(inputs);
    else this.relightGPU(inputs);
    this.lightDirty = false;
    return performance.now() - t0;
  }

  relightGPU({tg, A}) {
    const gl = this.gl, {prog: P, inTexture} = this.relightProg(A.width), rowLen = 4 * A.width;
    gl.bindFramebuffer(gl.FRAMEBUFFER, tg.fb);
    gl.useProgram(P);
    this.bindTex(P, 'C', this.cTex, 0);
    if (inTexture) {
      if (this.aTex) gl.deleteTexture(this.aTex);
      this.aTex = floatTexture(gl, A.width, A.height, A.data);
      this.bindTex(P, 'A', this.aTex, 1);
    }
    gl.uniform1i(gl.getUniformLocation(P, 'tpvC'), this.tpvC);
    gl.uniform1i(gl.getUniformLocation(P, 'vpr'), this.vpr);
    gl.uniform1i(gl.getUniformLocation(P, 'V'), this.m.vertices);
    gl.disable(gl.DEPTH_TEST);
    for (let p = 0; p < 3 * tg.G; p++) { // plane p: channel c = p / G, coefficients 4g ..
      const c = Math.floor(p / tg.G), arow = c * 4 * tg.G + 4 * (p - c * tg.G);
      gl.viewport(0, p * tg.RP, TEX_W, tg.RP);
      gl.uniform1i(gl.getUniformLocation(P, 'row0'), p * tg.RP);
      if (inTexture) gl.uniform1i(gl.getUniformLocation(P, 'arow0'), arow);
      else gl.uniform4fv(gl.getUniformLocation(P, 'Arows'), A.data.subarray(arow * rowLen, (arow + 4) * rowLen));
      gl.drawArrays(gl.TRIANGLES, 0, 3);
    }
    const probe = new Float32Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.FLOAT, probe); // waits for the pass
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  // Starts count workers, each given a contiguous range of vertices' c_v once.
  startWorkers(count) {
    const V = this.m.vertices, stride = this.m.coeff_stride, per = Math.ceil(V / count);
    this.workers = [];
    for (let v0 = 0; v0 < V; v0 += per) {
      const n = Math.min(per, V - v0), w = new Worker(url('/relight_worker.js'));
      w.postMessage({kind: 'coeffs', c: this.coeffs.slice(v0 * stride, (v0 + n) * stride), n, stride});
      this.workers.push({w, v0, n});
    }
  }

  async relightWorkers({L, N, tg, A}) {
    const NK = (2 * L + 1) ** 2, planes = 3 * tg.G, planeTexels = tg.RP * TEX_W;
    const outs = await Promise.all(this.workers.map(({w}) => new Promise(resolve => {
      w.onmessage = ev => resolve(ev.data.out);
      w.postMessage({kind: 'relight', A: A.data, rowLen: 4 * A.width, G: tg.G, N, NK});
    })));
    const all = new Float32Array(planes * planeTexels * 4);
    this.workers.forEach(({v0, n}, k) => {
      for (let p = 0; p < planes; p++)
        all.set(outs[k].subarray(p * n * 4, (p + 1) * n * 4), (p * planeTexels + v0) * 4);
    });
    const gl = this.gl;
    gl.bindTexture(gl.TEXTURE_2D, tg.tex);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, TEX_W, tg.rows, gl.RGBA, gl.FLOAT, all);
  }

  bindTex(prog, name, tex, unit) {
    const gl = this.gl;
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.uniform1i(gl.getUniformLocation(prog, name), unit);
  }

  // The camera's basis and view-projection matrix (column-major).
  camera() {
    const c = this.cam, f = norm(sub(c.at, c.eye)), r = norm(cross(f, c.up)), u = cross(r, f);
    const th = Math.tan(c.fov * Math.PI / 360), tw = th * this.canvas.width / this.canvas.height;
    const dist = Math.hypot(...sub(c.at, c.eye));
    const near = Math.max(dist - 2 * this.radius, dist * 1e-3), far = dist + 2 * this.radius;
    const a = -(far + near) / (far - near), b = -2 * far * near / (far - near);
    const e = c.eye, tr = [-dot(r, e), -dot(u, e), dot(f, e)];
    const M = [r[0] / tw, u[0] / th, -a * f[0], f[0], r[1] / tw, u[1] / th, -a * f[1], f[1],
               r[2] / tw, u[2] / th, -a * f[2], f[2], tr[0] / tw, tr[1] / th, a * tr[2] + b, -tr[2]];
    return {f, r, u, th, tw, M};
  }

  async draw() {
    const gl = this.gl, s = this.s, t0 = performance.now();
    let relightMs = null;
    if (this.lightDirty) relightMs = await this.relight();
    const cam = this.camera(), R = rotationMatrix(s.ypr), scale = Math.pow(2, s.exposure);
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.disable(gl.DEPTH_TEST);
    const B = this.bgProg;
    gl.useProgram(B);
    gl.uniform3fv(gl.getUniformLocation(B, 'camF'), cam.f);
    gl.uniform3fv(gl.getUniformLocation(B, 'camR'), cam.r);
    gl.uniform3fv(gl.getUniformLocation(B, 'camU'), cam.u);
    gl.uniform2f(gl.getUniformLocation(B, 'tanHalf'), cam.tw, cam.th);
    gl.uniformMatrix3fv(gl.getUniformLocation(B, 'mapRt'), false, R); // row-major R read as R^T
    gl.uniform1i(gl.getUniformLocation(B, 'useMap'), s.useMap ? 1 : 0);
    gl.uniform3fv(gl.getUniformLocation(B, 'flat_colour'), s.flat);
    gl.uniform1f(gl.getUniformLocation(B, 'exposure'), scale);
    this.bindTex(B, 'envTex', this.envTextures[s.map], 0);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const P = this.meshProg(s.degree);
    gl.useProgram(P);
    gl.enable(gl.DEPTH_TEST);
    gl.clear(gl.DEPTH_BUFFER_BIT);
    gl.uniformMatrix4fv(gl.getUniformLocation(P, 'viewProj'), false, cam.M);
    gl.uniform3fv(gl.getUniformLocation(P, 'eye'), this.cam.eye);
    gl.uniform3fv(gl.getUniformLocation(P, 'albedo'), s.albedo);
    gl.uniform1f(gl.getUniformLocation(P, 'kd'), s.kd);
    gl.uniform1f(gl.getUniformLocation(P, 'ks'), s.ks);
    gl.uniform1f(gl.getUniformLocation(P, 'exposure'), scale);
    gl.uniform1i(gl.getUniformLocation(P, 'shadows'), s.shadows ? 1 : 0);
    gl.uniform1fv(gl.getUniformLocation(P, 'dl'), zonalFactors(s.degree, 1));
    gl.uniform1fv(gl.getUniformLocation(P, 'sl'), zonalFactors(s.degree, s.shininess));
    gl.uniform1i(gl.getUniformLocation(P, 'planeRows'), this.target.RP);
    this.bindTex(P, 'Ltex', this.target.tex, 0);
    this.bindTex(P, 'Etex', this.eTex, 1);
    gl.bindVertexArray(this.vao);
    gl.drawArrays(gl.TRIANGLES, 0, this.m.triangles * 3);
    gl.bindVertexArray(null);
    const probe = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, probe); // waits for the frame
    const frameMs = performance.now() - t0;
    this.times.frame.push(frameMs);
    if (relightMs !== null) this.times.relight.push(relightMs);
    return {frameMs, relightMs};
  }

  // The canvas's pixels, RGBA, top row first.
  pixels() {
    const gl = this.gl, w = this.canvas.width, h = this.canvas.height, px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const out = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; y++) out.set(px.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return out;
  }

  // The map's rotation (degrees, --env-rotate's yaw, pitch, roll): what dragging sets.
  setRotation(ypr) { this.s.ypr = ypr.slice(); this.lightDirty = true; }
  set(key, value) {
    this.s[key] = value;
    if (key === 'map' || key === 'degree') this.lightDirty = true;
  }
}

// ---- the page ------------------------------------------------------------------------------

function b64(bytes) {
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

async function load() {
  const manifest = JSON.parse(new TextDecoder().decode(await fetchBytes('/data/manifest.json')));
  const [positions, normals, indices, coeffs] = await Promise.all(
    [manifest.positions, manifest.normals, manifest.indices, manifest.coeffs].map(fetchBytes));
  const maps = await Promise.all(manifest.maps.map(async mp => ({
    name: mp.name, pw: mp.preview_width, ph: mp.preview_height,
    coeffs: new Float64Array(await fetchBytes(mp.coeffs)),
    preview: new Float32Array(await fetchBytes(mp.preview))})));
  return {manifest, data: {positions: new Float32Array(positions), normals: new Float32Array(normals),
    indices: new Uint32Array(indices), coeffs: new Float32Array(coeffs), maps}};
}

// The settings of the URL (every one optional): eye, at, up, fov, map, yaw/pitch/roll or
// rotate=Y,P,R, degree, kd, ks, shininess, albedo, shadows, background=map|R,G,B, exposure.
function applyParams(v) {
  const c = v.cam;
  c.eye = vec('eye', 3, c.eye); c.at = vec('at', 3, c.at); c.up = vec('up', 3, c.up);
  c.fov = num('fov', c.fov);
  v.set('map', Math.min(Math.max(0, Math.round(num('map', 0))), v.maps.length - 1));
  v.set('degree', Math.min(Math.max(1, Math.round(num('degree', v.m.degree))), v.m.degree));
  for (const k of ['kd', 'ks', 'shininess', 'exposure']) v.set(k, num(k, v.s[k]));
  v.set('albedo', vec('albedo', 3, v.s.albedo));
  v.set('shadows', params.get('shadows') !== '0');
  const bg = params.get('background');
  if (bg !== null && bg !== 'map') { v.set('useMap', false); v.set('flat', vec('background', 3)); }
  v.setRotation(vec('rotate', 3, [num('yaw', 0), num('pitch', 0), num('roll', 0)]));
}

function bindControls(v, redraw) {
  const $ = id => document.getElementById(id);
  v.maps.forEach((mp, i) => $('map').add(new Option(mp.name, i)));
  for (let L = 1; L <= v.m.degree; L++) $('degree').add(new Option(String(L), L));
  const sync = () => {
    $('map').value = v.s.map; $('degree').value = v.s.degree; $('kd').value = v.s.kd; $('ks').value = v.s.ks;
    $('shininess').value = v.s.shininess; $('exposure').value = v.s.exposure;
    $('shadows').checked = v.s.shadows; $('background').checked = v.s.useMap;
  };
  sync();
  $('map').onchange = () => { v.set('map', Number($('map').value)); redraw(); };
  $('degree').onchange = () => { v.set('degree', Number($('degree').value)); redraw(); };
  for (const k of ['kd', 'ks', 'shininess', 'exposure'])
    $(k).oninput = () => { const x = Number($(k).value); if (isFinite(x) && (k === 'exposure' || x >= 0)) { v.set(k, x); redraw(); } };
  $('shadows').onchange = () => { v.set('shadows', $('shadows').checked); redraw(); };
  $('background').onchange = () => { v.set('useMap', $('background').checked); redraw(); };
  const canvas = v.canvas;
  let drag = null;
  canvas.oncontextmenu = e => e.preventDefault();
  canvas.onpointerdown = e => { drag = {x: e.clientX, y: e.clientY, orbit: e.shiftKey || e.button === 2}; canvas.setPointerCapture(e.pointerId); };
  canvas.onpointerup = () => { drag = null; };
  canvas.onpointermove = e => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.orbit) orbit(v, -dx * 0.01, -dy * 0.01);
    else v.setRotation([v.s.ypr[0] + dx * 0.5, Math.max(-90, Math.min(90, v.s.ypr[1] + dy * 0.5)), v.s.ypr[2]]);
    redraw();
  };
  canvas.onwheel = e => {
    e.preventDefault();
    const c = v.cam, k = Math.exp(e.deltaY * 0.001);
    c.eye = c.at.map((a, i) => a + (c.eye[i] - a) * k);
    redraw();
  };
}

// Turns the eye about the look-at point: a about the up axis, b towards it.
function orbit(v, a, b) {
  const c = v.cam, up = norm(c.up);
  let off = sub(c.eye, c.at);
  const rot = (p, axis, t) => { // Rodrigues
    const k = norm(axis), ct = Math.cos(t), st = Math.sin(t), kp = cross(k, p), kd = dot(k, p);
    return [0, 1, 2].map(i => p[i] * ct + kp[i] * st + k[i] * kd * (1 - ct));
  };
  off = rot(off, up, a);
  const side = cross(off, up);
  const turned = rot(off, side, b);
  if (Math.abs(dot(norm(turned), up)) < 0.995) off = turned;
  c.eye = [0, 1, 2].map(i => c.at[i] + off[i]);
}

// Test and bench mode (?test=1): after the first frame, each rotation of turn=Y,P,R;Y,P,R...
// through setRotation (what a drag calls); every frame's pixels and times go to #result.
async function runTest(v) {
  const frames = [], turns = (params.get('turn') || '').split(';').filter(Boolean);
  const idle = () => new Promise(resolve => setTimeout(resolve, 0)); // let the page answer between steps
  const first = await v.draw();
  const firstEpochMs = performance.timeOrigin + performance.now();
  frames.push(b64(v.pixels()));
  const relight = [];
  for (const t of turns) {
    await idle();
    v.setRotation(t.split(',').map(Number));
    relight.push((await v.draw()).relightMs);
    frames.push(b64(v.pixels()));
  }
  await idle();
  if (params.get('cpu') === '1') timeCpuRelight(v);
  const result = {width: v.canvas.width, height: v.canvas.height, first_frame_epoch_ms: firstEpochMs,
                  first_frame_ms: first.frameMs, first_relight_ms: first.relightMs, turn_relight_ms: relight,
                  cpu_relight_ms: v.cpuRelightMs, relight: v.workers ? 'workers' : 'gpu', vertices: v.m.vertices, degree: v.s.degree, frames};
  document.getElementById('result').textContent = JSON.stringify(result);
  document.title = 'ready';
}

// The alternative to the GPU pass, timed for docs/viewer.md: the same L_v = A(e) c_v for every
// vertex in JavaScript on one thread (what one worker thread would do), float sums.
function timeCpuRelight(v) {
  const L = v.s.degree, N = (L + 1) ** 2, NK = (2 * L + 1) ** 2, stride = v.m.coeff_stride;
  const A = relightMatrix(L, v.turnedCoeffs(L), v.relightCache), row = 4 * A.width;
  const c = v.coeffs, out = new Float32Array(v.m.vertices * 3 * N), t0 = performance.now();
  for (let vx = 0; vx < v.m.vertices; vx++) {
    const cv = vx * stride;
    for (let ch = 0; ch < 3; ch++)
      for (let j = 0; j < N; j++) {
        const a = (ch * 4 * Math.ceil(N / 4) + j) * row;
        let s = 0;
        for (let i = 0; i < NK; i++) s += A.data[a + i] * c[cv + i];
        out[(vx * 3 + ch) * N + j] = s;
      }
  }
  v.cpuRelightMs = performance.now() - t0;
}

async function main() {
  const canvas = document.getElementById('canvas'), readout = document.getElementById('readout');
  try {
    canvas.width = Math.round(num('width', 768));
    canvas.height = Math.round(num('height', 768));
    const {manifest, data} = await load();
    const v = new Viewer(canvas, manifest, data);
    window.viewer = v;
    applyParams(v);
    if (params.get('relight') === 'workers') v.startWorkers(Math.max(1, Math.round(num('threads', navigator.hardwareConcurrency || 2))));
    if (params.get('test') === '1') return await runTest(v);
    let pending = false, again = false, lastRelight = null;
    const redraw = () => {
      if (pending) { again = true; return; } // drawn once the frame in flight is done
      pending = true;
      requestAnimationFrame(async () => {
        const t = await v.draw();
        pending = false;
        if (again) { again = false; redraw(); }
        if (t.relightMs !== null) lastRelight = t.relightMs;
        readout.textContent = `frame   ${t.frameMs.toFixed(1)} ms\nrelight ${lastRelight.toFixed(1)} ms\n` +
          `${manifest.vertices} vertices, degree ${v.s.degree}\nmap turned ${v.s.ypr.map(x => x.toFixed(0)).join(', ')}`;
        document.title = 'ready'; // a frame is on the canvas
      });
    };
    bindControls(v, redraw);
    redraw();
  } catch (e) {
    readout.textContent = 'error: ' + e.message;
    document.getElementById('result').textContent = JSON.stringify({error: String(e.message)});
    document.title = 'error';
  }
}

main();
