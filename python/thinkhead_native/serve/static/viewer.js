// The thinkhead-native viewer: the whole head in WebGL2, its face motion as morph targets added
// on the GPU, the speech through WebAudio, and each frame chosen by the audio clock.
// Written for this project (no library, no CDN). The protocol: docs/protocol.md.
"use strict";

(() => {
  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  const tokenQuery = token ? "?token=" + encodeURIComponent(token) : "";
  const statusEl = document.getElementById("status");
  const canvas = document.getElementById("view");
  const LEAD_S = 0.15; // the first sound of an utterance is scheduled this far ahead
  const MAX_STATS = 20000;

  const api = {
    ready: false, error: null, mesh: null, utterances: {}, current: null, stats: [], late: 0,
    frameShown: null, audio: null,
  };
  window.thinkhead = api;
  const setStatus = (s) => { statusEl.textContent = s; };

  // ---- matrices (column-major, as WebGL takes them) ------------------------------------------
  const mat4 = {
    mul(a, b) {
      const o = new Float32Array(16);
      for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
      return o;
    },
    perspective(fovyDeg, aspect, near, far) {
      const f = 1 / Math.tan((fovyDeg * Math.PI) / 360);
      const o = new Float32Array(16);
      o[0] = f / aspect; o[5] = f; o[10] = (far + near) / (near - far); o[11] = -1;
      o[14] = (2 * far * near) / (near - far);
      return o;
    },
    fromRot3(m, t) { // m: row-major 3x3 array, t: translation
      return new Float32Array([m[0], m[3], m[6], 0, m[1], m[4], m[7], 0, m[2], m[5], m[8], 0,
        t[0], t[1], t[2], 1]);
    },
  };
  // yaw about y, pitch about x (positive: up), roll about z (positive: to the head's left).
  function rotation(yaw, pitch, roll) {
    const cy = Math.cos(yaw), sy = Math.sin(yaw);
    const cp = Math.cos(-pitch), sp = Math.sin(-pitch);
    const cr = Math.cos(-roll), sr = Math.sin(-roll);
    const ry = [cy, 0, sy, 0, 1, 0, -sy, 0, cy];
    const rx = [1, 0, 0, 0, cp, -sp, 0, sp, cp];
    const rz = [cr, -sr, 0, sr, cr, 0, 0, 0, 1];
    const m3 = (a, b) => {
      const o = new Array(9).fill(0);
      for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) for (let k = 0; k < 3; k++) o[i * 3 + j] += a[i * 3 + k] * b[k * 3 + j];
      return o;
    };
    return m3(m3(ry, rx), rz);
  }

  // ---- the mesh file (viewer_mesh.py) --------------------------------------------------------
  function parseMesh(buf) {
    const dv = new DataView(buf);
    const magic = String.fromCharCode(...new Uint8Array(buf, 0, 4));
    if (magic !== "THVM") throw new Error("mesh.bin: not a thinkhead viewer mesh");
    const n = dv.getUint32(4, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 16, n)));
    const base = 16 + n;
    const arrays = {};
    const kinds = { float32: Float32Array, uint32: Uint32Array, uint8: Uint8Array };
    for (const [name, spec] of Object.entries(header.arrays)) {
      const T = kinds[spec.dtype];
      const count = spec.shape.reduce((a, b) => a * b, 1);
      arrays[name] = new T(buf, base + spec.offset, count);
    }
    return { header, arrays };
  }

  // ---- WebGL2 ----------------------------------------------------------------------------------
  const MAX_MORPHS = 32;
  const TEX_W = 1024;
  const VS = `#version 300 es
precision highp float; precision highp int; precision highp sampler2D;
in vec3 a_pos; in vec3 a_nrm; in vec2 a_uv; in float a_jaw; in vec2 a_tongue;
uniform vec4 u_tongue;
uniform sampler2D u_morph; uniform int u_nmorph; uniform int u_rows; uniform float u_w[${MAX_MORPHS}];
uniform float u_jaw; uniform vec3 u_pivot; uniform mat4 u_model; uniform mat4 u_view; uniform mat4 u_proj;
uniform int u_eye; uniform vec3 u_eyeCentre; uniform mat3 u_eyeRot;
out vec3 v_pos; out vec3 v_nrm; out vec2 v_uv; out vec3 v_local;
void main() {
  vec3 p = a_pos;
  int vid = gl_VertexID;
  for (int m = 0; m < ${MAX_MORPHS}; m++) {
    if (m >= u_nmorph) break;
    float w = u_w[m];
    if (w != 0.0) p += w * texelFetch(u_morph, ivec2(vid % ${TEX_W}, m * u_rows + vid / ${TEX_W}), 0).xyz;
  }
  // The tongue's pose for the phone (tip dy, tip dz, back dy, back dz), before the jaw turns it.
  p.y += u_tongue.x * a_tongue.x + u_tongue.z * a_tongue.y;
  p.z += u_tongue.y * a_tongue.x + u_tongue.w * a_tongue.y;
  vec3 n = a_nrm;
  if (a_jaw > 0.5) {
    float c = cos(u_jaw), s = sin(u_jaw);
    vec3 q = p - u_pivot;
    p = u_pivot + vec3(q.x, c * q.y - s * q.z, s * q.y + c * q.z);
    n = vec3(n.x, c * n.y - s * n.z, s * n.y + c * n.z);
  }
  if (u_eye == 1) { p = u_eyeCentre + u_eyeRot * (p - u_eyeCentre); n = u_eyeRot * n; }
  v_local = p;
  vec4 w = u_model * vec4(p, 1.0);
  v_pos = w.xyz; v_nrm = mat3(u_model) * n; v_uv = a_uv;
  gl_Position = u_proj * u_view * w;
}`;
  const FS = `#version 300 es
precision highp float;
in vec3 v_pos; in vec3 v_nrm; in vec2 v_uv; in vec3 v_local;
uniform int u_kind; uniform vec3 u_color; uniform float u_spec; uniform float u_alpha;
uniform sampler2D u_tex; uniform vec3 u_camPos;
uniform vec3 u_eyeCentre; uniform vec3 u_gaze; uniform float u_irisCos; uniform float u_pupilCos;
uniform vec3 u_irisColor; uniform vec3 u_pupilColor;
out vec4 o_color;
void main() {
  vec3 base = u_color;
  if (u_kind == 0) base = texture(u_tex, v_uv).rgb;
  if (u_kind == 3) {
    float d = dot(normalize(v_local - u_eyeCentre), u_gaze);
    if (d > u_pupilCos) base = u_pupilColor; else if (d > u_irisCos) base = u_irisColor;
  }
  if (u_kind == 2) { o_color = vec4(base, u_alpha); return; }
  vec3 n = normalize(v_nrm);
  vec3 v = normalize(u_camPos - v_pos);
  if (dot(n, v) < 0.0) n = -n;
  vec3 l1 = normalize(vec3(0.35, 0.45, 1.0)), l2 = normalize(vec3(-0.7, 0.1, 0.5));
  float diff = 0.62 * max(dot(n, l1), 0.0) + 0.25 * max(dot(n, l2), 0.0) + 0.28;
  float spec = u_spec * pow(max(dot(n, normalize(l1 + v)), 0.0), 24.0);
  o_color = vec4(base * diff + vec3(spec), u_alpha);
}`;

  function compile(gl, type, src) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
    return s;
  }

  class HeadView {
    constructor(canvas, mesh) {
      const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
      if (!gl) throw new Error("WebGL2 is not available");
      this.gl = gl;
      this.mesh = mesh;
      const h = mesh.header, a = mesh.arrays;
      if (h.morphs > MAX_MORPHS) throw new Error("too many morph targets");
      const prog = gl.createProgram();
      gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
      gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
      gl.linkProgram(prog);
      if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(prog));
      this.prog = prog;
      this.u = {};
      const n = gl.getProgramParameter(prog, gl.ACTIVE_UNIFORMS);
      for (let i = 0; i < n; i++) {
        const name = gl.getActiveUniform(prog, i).name.replace(/\[0\]$/, "");
        this.u[name] = gl.getUniformLocation(prog, name);
      }
      this.vao = gl.createVertexArray();
      gl.bindVertexArray(this.vao);
      const attr = (name, data, size) => {
        const loc = gl.getAttribLocation(prog, name);
        const b = gl.createBuffer();
        gl.bindBuffer(gl.ARRAY_BUFFER, b);
        gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
        gl.enableVertexAttribArray(loc);
        gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
      };
      attr("a_pos", a.position, 3);
      attr("a_nrm", a.normal, 3);
      attr("a_uv", a.uv, 2);
      attr("a_jaw", a.jaw, 1);
      attr("a_tongue", a.tongue, 2);
      const ib = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, a.index, gl.STATIC_DRAW);
      // The morph targets: one RGBA32F texel per vertex and target (TEX_W wide, rows per target).
      const V = h.vertices, M = h.morphs;
      this.rows = Math.ceil(V / TEX_W);
      const texels = new Float32Array(TEX_W * this.rows * M * 4);
      for (let m = 0; m < M; m++) for (let v = 0; v < V; v++) {
        const src = (m * V + v) * 3, dst = (m * this.rows * TEX_W + v) * 4;
        texels[dst] = a.morph[src]; texels[dst + 1] = a.morph[src + 1]; texels[dst + 2] = a.morph[src + 2];
      }
      this.morphTex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE1);
      gl.bindTexture(gl.TEXTURE_2D, this.morphTex);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, TEX_W, this.rows * M, 0, gl.RGBA, gl.FLOAT, texels);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      this.skinTex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, this.skinTex);
      gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
      const [tw, th] = h.texture_size;
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB8, tw, th, 0, gl.RGB, gl.UNSIGNED_BYTE, a.texture);
      gl.generateMipmap(gl.TEXTURE_2D);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
      this.weights = new Float32Array(MAX_MORPHS);
      // Eyes: centre, radius (from their vertices), gaze at rest.
      this.eyes = {};
      for (const side of ["left", "right"]) {
        const m = h.meshes.find((x) => x.name === "eye_" + side);
        const c = h.eyes[side].centre;
        let r = 0;
        for (let v = m.first_vertex; v < m.first_vertex + m.vertex_count; v++) {
          const dx = a.position[v * 3] - c[0], dy = a.position[v * 3 + 1] - c[1], dz = a.position[v * 3 + 2] - c[2];
          r += Math.hypot(dx, dy, dz);
        }
        r /= m.vertex_count;
        const cosOf = (mm) => Math.cos(Math.asin(Math.min(0.99, mm / r)));
        this.eyes[side] = { centre: c, gaze: h.eyes[side].gaze, iris: cosOf(h.iris.radius_mm), pupil: cosOf(h.iris.pupil_radius_mm) };
      }
    }

    // state: {pcs: [K], blink: [2], gaze: [2], head: [6]} or null (rest)
    draw(state) {
      const gl = this.gl, h = this.mesh.header, u = this.u;
      const K = h.pcs;
      this.weights.fill(0);
      if (state && state.pcs) for (let k = 0; k < K; k++) this.weights[k] = state.pcs[k] - h.rest_pcs[k];
      if (state && state.blink) { this.weights[h.blink_morphs[0]] = state.blink[0]; this.weights[h.blink_morphs[1]] = state.blink[1]; }
      // The jaw follows the chin: its angle about the jaw joint from rest.
      const chin = h.chin_rest.slice();
      for (let m = 0; m < h.morphs; m++) for (let d = 0; d < 3; d++) chin[d] += this.weights[m] * h.chin_morph[m][d];
      const p = h.jaw_pivot;
      const ay = h.chin_rest[1] - p[1], az = h.chin_rest[2] - p[2], by = chin[1] - p[1], bz = chin[2] - p[2];
      const jaw = Math.atan2(ay * bz - az * by, ay * by + az * bz);
      const hp = state && state.head ? state.head : [0, 0, 0, 0, 0, 0];
      const model = mat4.fromRot3(rotation(hp[0], hp[1], hp[2]), [hp[3], hp[4], hp[5]]);
      const cam = h.camera;
      const proj = mat4.perspective(cam.fovy_deg, canvas.width / canvas.height, cam.near, cam.far);
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(0.32, 0.34, 0.38, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.useProgram(this.prog);
      gl.bindVertexArray(this.vao);
      gl.uniform1i(u.u_tex, 0);
      gl.uniform1i(u.u_morph, 1);
      gl.uniform1i(u.u_nmorph, h.morphs);
      gl.uniform1i(u.u_rows, this.rows);
      gl.uniform1fv(u.u_w, this.weights);
      gl.uniform1f(u.u_jaw, jaw);
      gl.uniform4fv(u.u_tongue, (state && h.tongue_poses[state.phone]) || [0, 0, 0, 0]);
      gl.uniform3fv(u.u_pivot, p);
      gl.uniformMatrix4fv(u.u_model, false, model);
      gl.uniformMatrix4fv(u.u_view, false, new Float32Array(cam.view));
      gl.uniformMatrix4fv(u.u_proj, false, proj);
      gl.uniform3fv(u.u_camPos, cam.eye);
      gl.uniform3fv(u.u_irisColor, h.iris.iris_color);
      gl.uniform3fv(u.u_pupilColor, h.iris.pupil_color);
      const gz = state && state.gaze ? state.gaze : [0, 0];
      const eyeRot = rotation(gz[0], gz[1], 0);
      for (const m of h.meshes) {
        const isEye = m.name.startsWith("eye_");
        gl.uniform1i(u.u_kind, { skin: 0, shaded: 1, unlit: 2, eye: 3 }[m.kind]);
        gl.uniform3fv(u.u_color, m.color);
        gl.uniform1f(u.u_spec, m.specular);
        gl.uniform1f(u.u_alpha, m.alpha);
        gl.uniform1i(u.u_eye, isEye ? 1 : 0);
        if (isEye) {
          const e = this.eyes[m.name.slice(4)];
          gl.uniform3fv(u.u_eyeCentre, e.centre);
          // row-major rotation -> column-major mat3
          gl.uniformMatrix3fv(u.u_eyeRot, false, new Float32Array([eyeRot[0], eyeRot[3], eyeRot[6], eyeRot[1], eyeRot[4], eyeRot[7], eyeRot[2], eyeRot[5], eyeRot[8]]));
          const g = e.gaze;
          gl.uniform3fv(u.u_gaze, [0, 1, 2].map((i) => eyeRot[i * 3] * g[0] + eyeRot[i * 3 + 1] * g[1] + eyeRot[i * 3 + 2] * g[2]));
          gl.uniform1f(u.u_irisCos, e.iris);
          gl.uniform1f(u.u_pupilCos, e.pupil);
        }
        if (m.cull) gl.enable(gl.CULL_FACE); else gl.disable(gl.CULL_FACE);
        if (m.alpha < 1) { gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false); }
        gl.drawElements(gl.TRIANGLES, m.index_count, gl.UNSIGNED_INT, m.first_index * 4);
        gl.disable(gl.BLEND); gl.depthMask(true);
      }
      return jaw;
    }

    // Pixel (x right, y down, CSS pixels of the canvas) of a head-frame point at rest.
    project(pt) {
      const cam = this.mesh.header.camera;
      const m = mat4.mul(mat4.perspective(cam.fovy_deg, canvas.width / canvas.height, cam.near, cam.far), new Float32Array(cam.view));
      const c = [0, 1, 2, 3].map((r) => m[r] * pt[0] + m[4 + r] * pt[1] + m[8 + r] * pt[2] + m[12 + r]);
      return [((c[0] / c[3] + 1) / 2) * canvas.clientWidth, ((1 - c[1] / c[3]) / 2) * canvas.clientHeight];
    }
  }

  // ---- audio -------------------------------------------------------------------------------------
  function audioGraph() {
    if (api.audio) return api.audio;
    const ctx = new AudioContext();
    const analyser = ctx.createAnalyser();
    analyser.fftSize = 512;
    analyser.connect(ctx.destination);
    api.audio = { ctx, analyser, buf: new Float32Array(analyser.fftSize) };
    return api.audio;
  }
  // The context time being heard now (the output's own timestamp when the browser gives one).
  function heardTime(ctx) {
    if (ctx.getOutputTimestamp) {
      const ts = ctx.getOutputTimestamp();
      if (ts.performanceTime > 0) return ts.contextTime + (performance.now() - ts.performanceTime) / 1000;
    }
    return ctx.currentTime - (ctx.outputLatency || 0);
  }
  function rms(a) {
    a.analyser.getFloatTimeDomainData(a.buf);
    let s = 0;
    for (const x of a.buf) s += x * x;
    return Math.sqrt(s / a.buf.length);
  }

  // ---- the connection ------------------------------------------------------------------------
  let ws = null;
  let nextId = 1;
  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${proto}//${location.host}/ws${tokenQuery}`);
    ws.onopen = () => ws.send(JSON.stringify({ type: "hello", version: 1, motion: ["pcs"] }));
    ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
    ws.onclose = () => { setStatus("disconnected"); api.connected = false; };
  }
  function onMessage(msg) {
    if (msg.type === "ready") { api.connected = true; api.server = msg; setStatus("ready"); return; }
    if (msg.type === "error") { api.lastError = msg; setStatus("error: " + msg.message); return; }
    const st = api.utterances[msg.id];
    if (!st || st.stopped) return; // a stopped utterance's last messages are dropped
    if (msg.type === "sentence") st.sentences.push(msg);
    else if (msg.type === "frames") {
      if (st.start === null && !st.hasAudio) st.start = audioGraph().ctx.currentTime + LEAD_S;
      for (const f of msg.frames) st.frames.push(f);
      st.fps = msg.fps;
    } else if (msg.type === "audio") {
      const a = audioGraph();
      st.hasAudio = true;
      if (st.start === null) st.start = a.ctx.currentTime + LEAD_S;
      const bytes = Uint8Array.from(atob(msg.data), (c) => c.charCodeAt(0));
      const pcm = new Int16Array(bytes.buffer, 0, msg.samples);
      const buf = a.ctx.createBuffer(1, pcm.length, msg.rate);
      const ch = buf.getChannelData(0);
      for (let i = 0; i < pcm.length; i++) ch[i] = pcm[i] / 32768;
      const src = a.ctx.createBufferSource();
      src.buffer = buf;
      src.connect(a.analyser);
      const when = st.start + msg.start_s;
      if (when < a.ctx.currentTime) api.late++;
      src.start(Math.max(when, a.ctx.currentTime));
      st.sources.push(src);
      st.audioEnd = Math.max(st.audioEnd, msg.start_s + pcm.length / msg.rate);
    } else if (msg.type === "end") { st.ended = msg; setStatus(`${msg.id}: ${msg.reason}, ${msg.sentences} sentence(s), ${msg.duration_s.toFixed(2)} s`); }
  }

  api.speak = (text) => {
    const id = "p" + nextId++;
    audioGraph().ctx.resume();
    if (api.current) api.stop();
    api.utterances[id] = { id, start: null, frames: [], sentences: [], sources: [], fps: 25, audioEnd: 0, hasAudio: false, ended: null, stopped: false };
    api.current = id;
    ws.send(JSON.stringify({ type: "say", id, text }));
    return id;
  };
  api.stop = () => { // barge-in
    const st = api.utterances[api.current];
    if (!st) return;
    st.stopped = true;
    for (const s of st.sources) { try { s.stop(); } catch (e) { /* not started */ } }
    ws.send(JSON.stringify({ type: "stop", id: st.id }));
    api.current = null;
  };

  // The motion at utterance time t: the frames either side, interpolated.
  function phoneAt(st, t) {
    for (const s of st.sentences) {
      const u = t - s.offset_s;
      if (u < 0 || u >= s.duration_s) continue;
      for (const p of s.phones) if (u >= p.start && u < p.end) return p.phone;
    }
    return null;
  }
  function motionAt(st, t) {
    const m = frameAt(st, t);
    if (m) m.state = Object.assign({}, m.state, { phone: phoneAt(st, t) });
    return m;
  }
  function frameAt(st, t) {
    const f = st.frames;
    if (!f.length || t < f[0].t) return null;
    let lo = 0, hi = f.length - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (f[mid].t <= t) lo = mid; else hi = mid - 1; }
    const a = f[lo], b = f[lo + 1];
    if (!b || b.t - a.t > 1.5 / st.fps) return { state: a, t: a.t, index: lo };
    const w = Math.min(1, (t - a.t) / (b.t - a.t));
    const mix = (x, y) => x.map((v, i) => v + w * (y[i] - v));
    return { state: { pcs: mix(a.pcs, b.pcs), blink: mix(a.blink, b.blink), gaze: mix(a.gaze, b.gaze), head: mix(a.head, b.head) }, t: a.t + w * (b.t - a.t), index: lo };
  }

  // Draw one utterance's motion at time t, still (for pictures and tests).
  api.showAt = (id, t) => {
    const st = api.utterances[id];
    api.paused = true;
    const m = st ? motionAt(st, t) : null;
    return view.draw(m ? m.state : null);
  };
  api.resume = () => { api.paused = false; };
  api.mouthPixel = () => view.project(api.mesh.header.mouth);

  let view = null;
  function frame(now) {
    requestAnimationFrame(frame);
    if (api.paused) return;
    const st = api.utterances[api.current];
    let state = null, record = null;
    if (st && st.start !== null && api.audio) {
      const pos = heardTime(api.audio.ctx) - st.start;
      const m = motionAt(st, pos);
      if (m) state = m.state;
      if (pos >= 0 && pos <= st.audioEnd + 0.2 && api.stats.length < MAX_STATS) {
        // What the test compares: the motion time shown, the sound in the graph right now.
        record = { id: st.id, perf: now, audio: pos, shown: m ? m.t : null, rms: rms(api.audio), ctx: api.audio.ctx.currentTime, start: st.start };
      }
      if (st.ended && pos > Math.max(st.audioEnd, st.frames.length ? st.frames[st.frames.length - 1].t : 0) + 0.3) api.current = null;
    }
    api.frameShown = view.draw(state);
    if (record) { record.jaw = api.frameShown; api.stats.push(record); }
  }

  async function start() {
    try {
      const res = await fetch("mesh.bin" + tokenQuery);
      if (!res.ok) throw new Error("mesh.bin: HTTP " + res.status);
      api.mesh = parseMesh(await res.arrayBuffer());
      view = new HeadView(canvas, api.mesh);
      view.draw(null);
      connect();
      document.getElementById("say").onclick = () => api.speak(document.getElementById("text").value);
      document.getElementById("stop").onclick = () => api.stop();
      requestAnimationFrame(frame);
      api.ready = true;
    } catch (e) {
      api.error = String(e);
      setStatus("error: " + e);
    }
  }
  start();
})();
