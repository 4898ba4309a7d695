// ARCADE's compact WebGL renderer (an ES module, no dependencies).
//
// Why our own and not three.js: the pages draw a robot and a table-top scene
// made of a handful of primitives, meshes and paths; this file does exactly
// that in a few hundred lines, ships inside the binary with no build step,
// and works on WebGL 1 (including software rendering, SwiftShader, as in
// headless browsers) and in WebXR sessions.
//
// What it draws: boxes, cylinders, capsules and spheres (cylinders and
// capsules along their local z axis, like URDF), triangle meshes (flat
// shaded), polylines as thin tubes (`tube`) or 1-pixel line strips (`lines`),
// each with a colour and a rigid pose. The world is z-up (a robot's base
// frame). Matrices are column-major Float32Arrays of 16, as WebGL wants.

// ---------------------------------------------------------------- matrices

export const mat4 = {
  identity() {
    const m = new Float32Array(16);
    m[0] = m[5] = m[10] = m[15] = 1;
    return m;
  },
  multiply(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++) {
      for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    }
    return o;
  },
  // Pose [x, y, z, qx, qy, qz, qw] to a matrix.
  fromPose(p, offset = 0) {
    const x = p[offset], y = p[offset + 1], z = p[offset + 2];
    let qx = p[offset + 3], qy = p[offset + 4], qz = p[offset + 5], qw = p[offset + 6];
    const n = Math.hypot(qx, qy, qz, qw) || 1;
    qx /= n; qy /= n; qz /= n; qw /= n;
    const m = new Float32Array(16);
    m[0] = 1 - 2 * (qy * qy + qz * qz);
    m[1] = 2 * (qx * qy + qz * qw);
    m[2] = 2 * (qx * qz - qy * qw);
    m[4] = 2 * (qx * qy - qz * qw);
    m[5] = 1 - 2 * (qx * qx + qz * qz);
    m[6] = 2 * (qy * qz + qx * qw);
    m[8] = 2 * (qx * qz + qy * qw);
    m[9] = 2 * (qy * qz - qx * qw);
    m[10] = 1 - 2 * (qx * qx + qy * qy);
    m[12] = x; m[13] = y; m[14] = z; m[15] = 1;
    return m;
  },
  translation(x, y, z) {
    const m = mat4.identity();
    m[12] = x; m[13] = y; m[14] = z;
    return m;
  },
  rotationX(a) {
    const m = mat4.identity();
    const c = Math.cos(a), s = Math.sin(a);
    m[5] = c; m[6] = s; m[9] = -s; m[10] = c;
    return m;
  },
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2);
    const m = new Float32Array(16);
    m[0] = f / aspect;
    m[5] = f;
    m[10] = (far + near) / (near - far);
    m[11] = -1;
    m[14] = (2 * far * near) / (near - far);
    return m;
  },
  lookAt(eye, target, up) {
    let zx = eye[0] - target[0], zy = eye[1] - target[1], zz = eye[2] - target[2];
    let l = Math.hypot(zx, zy, zz) || 1;
    zx /= l; zy /= l; zz /= l;
    let xx = up[1] * zz - up[2] * zy, xy = up[2] * zx - up[0] * zz, xz = up[0] * zy - up[1] * zx;
    l = Math.hypot(xx, xy, xz) || 1;
    xx /= l; xy /= l; xz /= l;
    const yx = zy * xz - zz * xy, yy = zz * xx - zx * xz, yz = zx * xy - zy * xx;
    const m = new Float32Array(16);
    m[0] = xx; m[1] = yx; m[2] = zx;
    m[4] = xy; m[5] = yy; m[6] = zy;
    m[8] = xz; m[9] = yz; m[10] = zz;
    m[12] = -(xx * eye[0] + xy * eye[1] + xz * eye[2]);
    m[13] = -(yx * eye[0] + yy * eye[1] + yz * eye[2]);
    m[14] = -(zx * eye[0] + zy * eye[1] + zz * eye[2]);
    m[15] = 1;
    return m;
  },
};

// ---------------------------------------------------------------- geometry
// A geometry is {positions: Float32Array, normals: Float32Array} of
// unindexed triangles (flat or smooth normals per vertex).

function pushTri(pos, nor, a, b, c, na, nb, nc) {
  pos.push(...a, ...b, ...c);
  if (na) {
    nor.push(...na, ...nb, ...nc);
  } else {
    const ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    let nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const l = Math.hypot(nx, ny, nz) || 1;
    nx /= l; ny /= l; nz /= l;
    nor.push(nx, ny, nz, nx, ny, nz, nx, ny, nz);
  }
}

function done(pos, nor) {
  return { positions: new Float32Array(pos), normals: new Float32Array(nor) };
}

export const geometry = {
  box(sx, sy, sz) {
    const x = sx / 2, y = sy / 2, z = sz / 2;
    const p = [[-x, -y, -z], [x, -y, -z], [x, y, -z], [-x, y, -z], [-x, -y, z], [x, -y, z], [x, y, z], [-x, y, z]];
    const faces = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [3, 0, 4, 7]];
    const pos = [], nor = [];
    for (const [a, b, c, d] of faces) {
      pushTri(pos, nor, p[a], p[b], p[c]);
      pushTri(pos, nor, p[a], p[c], p[d]);
    }
    return done(pos, nor);
  },
  // A surface of revolution about z: profile is [[radius, z, normalR, normalZ], ...] bottom to top.
  lathe(profile, segments = 24) {
    const pos = [], nor = [];
    for (let i = 0; i < segments; i++) {
      const a0 = (i / segments) * 2 * Math.PI, a1 = ((i + 1) / segments) * 2 * Math.PI;
      const c0 = Math.cos(a0), s0 = Math.sin(a0), c1 = Math.cos(a1), s1 = Math.sin(a1);
      for (let k = 0; k + 1 < profile.length; k++) {
        const [r0, z0, nr0, nz0] = profile[k], [r1, z1, nr1, nz1] = profile[k + 1];
        const p00 = [r0 * c0, r0 * s0, z0], p01 = [r0 * c1, r0 * s1, z0];
        const p10 = [r1 * c0, r1 * s0, z1], p11 = [r1 * c1, r1 * s1, z1];
        const n00 = [nr0 * c0, nr0 * s0, nz0], n01 = [nr0 * c1, nr0 * s1, nz0];
        const n10 = [nr1 * c0, nr1 * s0, nz1], n11 = [nr1 * c1, nr1 * s1, nz1];
        if (r0 > 1e-9) pushTri(pos, nor, p00, p01, p11, n00, n01, n11);
        if (r1 > 1e-9) pushTri(pos, nor, p00, p11, p10, n00, n11, n10);
      }
    }
    return done(pos, nor);
  },
  cylinder(radius, length, segments = 24) {
    const h = length / 2;
    // Caps and side with their own normals (duplicated rims).
    const side = geometry.lathe([[radius, -h, 1, 0], [radius, h, 1, 0]], segments);
    const bottom = geometry.lathe([[0, -h, 0, -1], [radius, -h, 0, -1]], segments);
    const top = geometry.lathe([[radius, h, 0, 1], [0, h, 0, 1]], segments);
    return geometry.merge([side, bottom, top]);
  },
  sphere(radius, segments = 20) {
    const prof = [];
    const rings = Math.max(4, Math.round(segments / 2));
    for (let k = 0; k <= rings; k++) {
      const a = -Math.PI / 2 + (k / rings) * Math.PI;
      prof.push([radius * Math.cos(a), radius * Math.sin(a), Math.cos(a), Math.sin(a)]);
    }
    return geometry.lathe(prof, segments);
  },
  // A capsule along z: a cylinder of `length` with hemispherical ends.
  capsule(radius, length, segments = 20) {
    const h = length / 2;
    const prof = [];
    const rings = Math.max(2, Math.round(segments / 4));
    for (let k = 0; k <= rings; k++) {
      const a = -Math.PI / 2 + (k / rings) * (Math.PI / 2);
      prof.push([radius * Math.cos(a), -h + radius * Math.sin(a), Math.cos(a), Math.sin(a)]);
    }
    for (let k = 0; k <= rings; k++) {
      const a = (k / rings) * (Math.PI / 2);
      prof.push([radius * Math.cos(a), h + radius * Math.sin(a), Math.cos(a), Math.sin(a)]);
    }
    return geometry.lathe(prof, segments);
  },
  // Triangle mesh from flat vertex [x, y, z, ...] and triangle [i, j, k, ...] arrays (flat shaded).
  mesh(vertices, triangles) {
    const pos = [], nor = [];
    const v = (i) => [vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]];
    for (let t = 0; t + 2 < triangles.length; t += 3) {
      pushTri(pos, nor, v(triangles[t]), v(triangles[t + 1]), v(triangles[t + 2]));
    }
    return done(pos, nor);
  },
  // A polyline [[x, y, z], ...] as a tube of `radius` (in world units).
  tube(points, radius, sides = 6) {
    const pos = [], nor = [];
    for (let i = 0; i + 1 < points.length; i++) {
      const a = points[i], b = points[i + 1];
      const d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
      const len = Math.hypot(...d);
      if (len < 1e-9) continue;
      d[0] /= len; d[1] /= len; d[2] /= len;
      // Two unit vectors perpendicular to d.
      const ref = Math.abs(d[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
      let u = [d[1] * ref[2] - d[2] * ref[1], d[2] * ref[0] - d[0] * ref[2], d[0] * ref[1] - d[1] * ref[0]];
      const ul = Math.hypot(...u);
      u = u.map((x) => x / ul);
      const w = [d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]];
      for (let s = 0; s < sides; s++) {
        const a0 = (s / sides) * 2 * Math.PI, a1 = ((s + 1) / sides) * 2 * Math.PI;
        const n0 = [0, 1, 2].map((k) => Math.cos(a0) * u[k] + Math.sin(a0) * w[k]);
        const n1 = [0, 1, 2].map((k) => Math.cos(a1) * u[k] + Math.sin(a1) * w[k]);
        const p = (c, n) => [c[0] + radius * n[0], c[1] + radius * n[1], c[2] + radius * n[2]];
        pushTri(pos, nor, p(a, n0), p(a, n1), p(b, n1), n0, n1, n1);
        pushTri(pos, nor, p(a, n0), p(b, n1), p(b, n0), n0, n1, n0);
      }
    }
    return done(pos, nor);
  },
  merge(list) {
    let n = 0;
    for (const g of list) n += g.positions.length;
    const positions = new Float32Array(n), normals = new Float32Array(n);
    let o = 0;
    for (const g of list) {
      positions.set(g.positions, o);
      normals.set(g.normals, o);
      o += g.positions.length;
    }
    return { positions, normals };
  },
};

// ---------------------------------------------------------------- renderer

const MESH_VS = `
attribute vec3 aPos;
attribute vec3 aNor;
uniform mat4 uModel;
uniform mat4 uViewProj;
varying vec3 vNor;
void main() {
  vNor = mat3(uModel) * aNor;
  gl_Position = uViewProj * uModel * vec4(aPos, 1.0);
}`;

const MESH_FS = `
precision mediump float;
uniform vec4 uColor;
varying vec3 vNor;
void main() {
  vec3 n = normalize(vNor);
  vec3 l1 = normalize(vec3(0.4, 0.3, 0.85));
  vec3 l2 = normalize(vec3(-0.6, -0.5, 0.2));
  float d = 0.38 + 0.55 * max(dot(n, l1), 0.0) + 0.2 * max(dot(n, l2), 0.0);
  gl_FragColor = vec4(uColor.rgb * d, uColor.a);
}`;

const LINE_VS = `
attribute vec3 aPos;
uniform mat4 uModel;
uniform mat4 uViewProj;
void main() { gl_Position = uViewProj * uModel * vec4(aPos, 1.0); }`;

const LINE_FS = `
precision mediump float;
uniform vec4 uColor;
void main() { gl_FragColor = uColor; }`;

// The geometry of a shape as the servers describe it (`kind` box / cylinder / capsule / sphere /
// mesh, sizes in metres), or null for a kind this renderer does not draw.
export function shapeGeometry(s) {
  switch (s.kind) {
    case "box": return geometry.box(...s.size);
    case "cylinder": return geometry.cylinder(s.radius, s.length);
    case "capsule": return geometry.capsule(s.radius, s.length);
    case "sphere": return geometry.sphere(s.radius);
    case "mesh": return geometry.mesh(s.vertices, s.triangles);
    default: return null;
  }
}

function compile(gl, vs, fs) {
  const prog = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
      throw new Error("shader: " + gl.getShaderInfoLog(s));
    }
    gl.attachShader(prog, s);
  }
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) {
    throw new Error("program: " + gl.getProgramInfoLog(prog));
  }
  return prog;
}

// One drawable: geometry buffers, colour, pose matrix, visibility.
class Item {
  constructor(renderer, kind, color) {
    this.r = renderer;
    this.kind = kind; // "mesh" | "lines"
    this.color = color;
    this.matrix = mat4.identity();
    this.visible = true;
    this.count = 0;
    this.pos = renderer.gl.createBuffer();
    this.nor = kind === "mesh" ? renderer.gl.createBuffer() : null;
  }
  setGeometry(g) {
    const gl = this.r.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.pos);
    gl.bufferData(gl.ARRAY_BUFFER, g.positions, gl.STATIC_DRAW);
    if (this.nor) {
      gl.bindBuffer(gl.ARRAY_BUFFER, this.nor);
      gl.bufferData(gl.ARRAY_BUFFER, g.normals, gl.STATIC_DRAW);
    }
    this.count = g.positions.length / 3;
    return this;
  }
  remove() {
    this.r.items = this.r.items.filter((i) => i !== this);
    this.r.gl.deleteBuffer(this.pos);
    if (this.nor) this.r.gl.deleteBuffer(this.nor);
  }
}

export class Renderer {
  constructor(canvas, options = {}) {
    const attrs = { antialias: true, alpha: true, preserveDrawingBuffer: true, xrCompatible: !!options.xr };
    const gl = canvas.getContext("webgl", attrs) || canvas.getContext("experimental-webgl", attrs);
    if (!gl) throw new Error("WebGL is not available in this browser");
    this.canvas = canvas;
    this.gl = gl;
    this.items = [];
    this.background = [0.93, 0.94, 0.96, 1];
    this.mesh = compile(gl, MESH_VS, MESH_FS);
    this.line = compile(gl, LINE_VS, LINE_FS);
    this.loc = {};
    for (const [name, prog] of [["mesh", this.mesh], ["line", this.line]]) {
      this.loc[name] = {
        aPos: gl.getAttribLocation(prog, "aPos"),
        aNor: gl.getAttribLocation(prog, "aNor"),
        uModel: gl.getUniformLocation(prog, "uModel"),
        uViewProj: gl.getUniformLocation(prog, "uViewProj"),
        uColor: gl.getUniformLocation(prog, "uColor"),
      };
    }
    gl.enable(gl.DEPTH_TEST);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
  }

  // A solid shape: `g` from `geometry.*`, `color` [r, g, b, a] in 0..1.
  add(g, color) {
    const it = new Item(this, "mesh", color).setGeometry(g);
    this.items.push(it);
    return it;
  }

  // A polyline drawn as a tube of `radius` (0: a 1-pixel line strip).
  addPath(points, color, radius = 0.004) {
    if (radius > 0) return this.add(geometry.tube(points, radius), color);
    const it = new Item(this, "lines", color);
    it.setGeometry({ positions: new Float32Array(points.flat()) });
    it.mode = this.gl.LINE_STRIP;
    this.items.push(it);
    return it;
  }

  // Pairs of points as 1-pixel line segments (grids, axes).
  addSegments(flat, color) {
    const it = new Item(this, "lines", color);
    it.setGeometry({ positions: new Float32Array(flat) });
    it.mode = this.gl.LINES;
    this.items.push(it);
    return it;
  }

  resize() {
    const c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(c.clientWidth * dpr)), h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) {
      c.width = w;
      c.height = h;
    }
  }

  // Draws every visible item with `viewProj` into the current framebuffer and viewport.
  drawView(viewProj) {
    const gl = this.gl;
    // Opaque first, then translucent, so that the translucent blend over them.
    const order = this.items.filter((i) => i.visible && i.count > 0);
    order.sort((a, b) => (a.color[3] < 1 ? 1 : 0) - (b.color[3] < 1 ? 1 : 0));
    for (const it of order) {
      const isMesh = it.kind === "mesh";
      const prog = isMesh ? this.mesh : this.line;
      const loc = this.loc[isMesh ? "mesh" : "line"];
      gl.useProgram(prog);
      gl.uniformMatrix4fv(loc.uViewProj, false, viewProj);
      gl.uniformMatrix4fv(loc.uModel, false, it.matrix);
      gl.uniform4fv(loc.uColor, it.color);
      gl.bindBuffer(gl.ARRAY_BUFFER, it.pos);
      gl.enableVertexAttribArray(loc.aPos);
      gl.vertexAttribPointer(loc.aPos, 3, gl.FLOAT, false, 0, 0);
      if (isMesh) {
        gl.bindBuffer(gl.ARRAY_BUFFER, it.nor);
        gl.enableVertexAttribArray(loc.aNor);
        gl.vertexAttribPointer(loc.aNor, 3, gl.FLOAT, false, 0, 0);
        gl.drawArrays(gl.TRIANGLES, 0, it.count);
        gl.disableVertexAttribArray(loc.aNor);
      } else {
        gl.drawArrays(it.mode, 0, it.count);
      }
    }
  }

  // Draws the scene on the canvas as `camera` sees it.
  render(camera) {
    const gl = this.gl;
    this.resize();
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clearColor(...this.background);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const aspect = this.canvas.width / this.canvas.height;
    const vp = mat4.multiply(mat4.perspective(camera.fovy, aspect, 0.02, 50), camera.view());
    this.drawView(vp);
  }
}

// ---------------------------------------------------------------- camera

// An orbit camera about `target` (z-up): drag to orbit, shift-drag or
// right-drag to pan, wheel to zoom.
export class OrbitCamera {
  constructor(canvas, { target = [0.6, 0, 0.8], distance = 1.9, yaw = -0.95, pitch = 0.72 } = {}) {
    this.target = target.slice();
    this.distance = distance;
    this.yaw = yaw;
    this.pitch = pitch;
    this.fovy = (45 * Math.PI) / 180;
    this.onChange = () => {};
    let drag = null;
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
    canvas.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointerup", () => (drag = null));
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      if (drag.pan) {
        const s = this.distance * 0.0015;
        const rx = -Math.sin(this.yaw), ry = Math.cos(this.yaw);
        this.target[0] -= (dx * rx) * s;
        this.target[1] -= (dx * ry) * s;
        this.target[2] += dy * s;
      } else {
        this.yaw -= dx * 0.008;
        this.pitch = Math.max(-1.45, Math.min(1.45, this.pitch + dy * 0.008));
      }
      this.onChange();
    });
    canvas.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        this.distance = Math.max(0.3, Math.min(12, this.distance * Math.exp(e.deltaY * 0.001)));
        this.onChange();
      },
      { passive: false },
    );
  }
  eye() {
    const c = Math.cos(this.pitch);
    return [
      this.target[0] + this.distance * c * Math.cos(this.yaw),
      this.target[1] + this.distance * c * Math.sin(this.yaw),
      this.target[2] + this.distance * Math.sin(this.pitch),
    ];
  }
  view() {
    return mat4.lookAt(this.eye(), this.target, [0, 0, 1]);
  }
}

// ---------------------------------------------------------------- WebXR

// Whether the browser offers immersive AR (Quest, Vision Pro browsers).
export async function arSupported() {
  try {
    return !!(navigator.xr && (await navigator.xr.isSessionSupported("immersive-ar")));
  } catch (e) {
    return false;
  }
}

// Starts an immersive-ar session showing the renderer's scene in the room:
// the scene's origin (the robot's base) on the floor 1.2 m in front of where
// the session started, z up turned to the room's y up. `onFrame(t)` runs
// before each frame (to move the robot). Resolves to the XRSession.
export async function startAR(renderer, onFrame) {
  const gl = renderer.gl;
  const session = await navigator.xr.requestSession("immersive-ar", { optionalFeatures: ["local-floor"] });
  if (gl.makeXRCompatible) await gl.makeXRCompatible();
  session.updateRenderState({ baseLayer: new XRWebGLLayer(session, gl) });
  let space;
  try {
    space = await session.requestReferenceSpace("local-floor");
  } catch (e) {
    space = await session.requestReferenceSpace("local");
  }
  const place = mat4.multiply(mat4.translation(0, 0, -1.2), mat4.rotationX(-Math.PI / 2));
  const frame = (t, xrFrame) => {
    session.requestAnimationFrame(frame);
    onFrame(t);
    const pose = xrFrame.getViewerPose(space);
    if (!pose) return;
    const layer = session.renderState.baseLayer;
    gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    for (const view of pose.views) {
      const vpt = layer.getViewport(view);
      gl.viewport(vpt.x, vpt.y, vpt.width, vpt.height);
      const vp = mat4.multiply(view.projectionMatrix, mat4.multiply(view.transform.inverse.matrix, place));
      renderer.drawView(vp);
    }
  };
  session.requestAnimationFrame(frame);
  return session;
}
