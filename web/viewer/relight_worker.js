// relight_worker.js: L_v = A(e) c_v for one range of vertices, on a thread of its own (the
// page's `relight=workers`, docs/viewer.md). Told once its vertices' c_v, then for each map
// turn A (viewer.js's packed rows); answers the light in the light target's plane layout:
// plane p = c G + g, then vertex, then 4 coefficients.
'use strict';
let c = null, n = 0, stride = 0;
onmessage = ev => {
  const m = ev.data;
  if (m.kind === 'coeffs') {
    c = m.c; n = m.n; stride = m.stride;
    return;
  }
  const {A, rowLen, G, N, NK} = m, out = new Float32Array(3 * G * n * 4);
  for (let v = 0; v < n; v++) {
    const cv = v * stride;
    for (let ch = 0; ch < 3; ch++)
      for (let j = 0; j < N; j++) {
        const a = (ch * 4 * G + j) * rowLen, g = j >> 2;
        let s = 0;
        for (let i = 0; i < NK; i++) s += A[a + i] * c[cv + i];
        out[((ch * G + g) * n + v) * 4 + (j & 3)] = s;
      }
  }
  postMessage({out}, [out.buffer]);
};
