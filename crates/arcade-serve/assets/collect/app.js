// Live collection from a WebXR headset: the right palm's pose and the pinch go to the server
// over a WebSocket, one goal at a time; each answer carries the poses of the robot's links
// (the server's forward kinematics), drawn as the digital twin at the hand. On a desktop
// browser the page shows the twin and the recording controls, and says that AR is unavailable.

import { Renderer, OrbitCamera, mat4, arSupported, shapeGeometry } from "/assets/common/renderer.js";

const $ = (id) => document.getElementById(id);

const state = {
  links: [], // per drawn link: [{item, origin}]
  ws: null,
  seq: 0,
  inFlight: false,
  session: null,
  xrFromBase: null, // 4x4, set by the calibration pinch
  leftPinched: false,
  recording: false,
};

function build(r, session) {
  if (session.scene) {
    for (const o of session.scene.objects) {
      const g = shapeGeometry(o);
      if (g) r.add(g, o.task_object ? [0.92, 0.7, 0.15, 1] : [0.66, 0.56, 0.45, 1]).matrix = mat4.fromPose(o.origin);
    }
  }
  state.links = session.robot.links.map((link) =>
    link.shapes
      .map((s) => {
        const g = shapeGeometry(s);
        return g ? { item: r.add(g, s.rgba), origin: mat4.fromPose(s.origin) } : null;
      })
      .filter(Boolean),
  );
}

// Link matrices in the robot base frame, then `place` (identity on the desktop).
function setLinks(poses, place) {
  state.links.forEach((shapes, i) => {
    if (!poses[i]) return;
    const m = mat4.multiply(place, mat4.fromPose(poses[i]));
    for (const s of shapes) s.item.matrix = mat4.multiply(m, s.origin);
  });
  state.lastPoses = poses;
}

function showStatus(s) {
  if (!s) return;
  state.recording = !!s.recording;
  $("rec").textContent =
    `${s.recording ? "● recording" : "not recording"} · ${s.samples} samples, ${Number(s.seconds).toFixed(1)} s · ${s.saved_episodes} saved`;
  $("rec").dataset.recording = s.recording ? "yes" : "no";
  if (s.message) $("message").textContent = s.message;
}

function send(msg) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(msg));
}

function connect(place) {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  state.ws = ws;
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "hello") {
      setLinks(m.links, place());
      showStatus(m.status);
      document.body.dataset.ws = "open";
    } else if (m.type === "joints") {
      state.inFlight = false;
      setLinks(m.links, place());
      $("ik").textContent = `IK: ${m.outcome} (${(m.position_error_m * 1000).toFixed(1)} mm, ${m.latency_us.toFixed(0)} us)`;
    } else if (m.type === "status") {
      showStatus(m);
    } else if (m.type === "error") {
      state.inFlight = false;
      $("message").textContent = m.error;
    }
  };
  ws.onclose = () => {
    document.body.dataset.ws = "closed";
    $("rec").textContent = "disconnected from the server";
  };
}

// ---- small rigid-transform helpers (column-major 4x4, as mat4 uses)

function invertRigid(m) {
  const r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
  const t = [m[12], m[13], m[14]];
  const o = mat4.identity();
  // Transpose the rotation.
  o[0] = r[0]; o[1] = r[3]; o[2] = r[6];
  o[4] = r[1]; o[5] = r[4]; o[6] = r[7];
  o[8] = r[2]; o[9] = r[5]; o[10] = r[8];
  o[12] = -(o[0] * t[0] + o[4] * t[1] + o[8] * t[2]);
  o[13] = -(o[1] * t[0] + o[5] * t[1] + o[9] * t[2]);
  o[14] = -(o[2] * t[0] + o[6] * t[1] + o[10] * t[2]);
  return o;
}

function pose7(m) {
  const [m00, m10, m20, , m01, m11, m21, , m02, m12, m22] = m;
  const tr = m00 + m11 + m22;
  let q;
  if (tr > 0) {
    const s = 2 * Math.sqrt(1 + tr);
    q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, s / 4];
  } else if (m00 > m11 && m00 > m22) {
    const s = 2 * Math.sqrt(1 + m00 - m11 - m22);
    q = [s / 4, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s];
  } else if (m11 > m22) {
    const s = 2 * Math.sqrt(1 + m11 - m00 - m22);
    q = [(m01 + m10) / s, s / 4, (m12 + m21) / s, (m02 - m20) / s];
  } else {
    const s = 2 * Math.sqrt(1 + m22 - m00 - m11);
    q = [(m02 + m20) / s, (m12 + m21) / s, s / 4, (m10 - m01) / s];
  }
  return [m[12], m[13], m[14], ...q];
}

function rotationY(a) {
  const c = Math.cos(a), s = Math.sin(a);
  const m = mat4.identity();
  m[0] = c; m[2] = -s; m[8] = s; m[10] = c;
  return m;
}

// The gripper frame in the WebXR palm joint's frame: the gripper's x (approach) along the
// fingers (the joint's -z), its z out of the back of the hand (the joint's y).
const PALM_FROM_GRIPPER = (() => {
  const m = mat4.identity();
  m[0] = 0; m[1] = 0; m[2] = -1; // x axis
  m[4] = -1; m[5] = 0; m[6] = 0; // y axis
  m[8] = 0; m[9] = 1; m[10] = 0; // z axis
  return m;
})();

const Z_UP_TO_Y_UP = mat4.rotationX(-Math.PI / 2);

function distance(a, b) {
  const p = a.transform.position, q = b.transform.position;
  return Math.hypot(p.x - q.x, p.y - q.y, p.z - q.z);
}

async function startXR(renderer) {
  const gl = renderer.gl;
  const xr = await navigator.xr.requestSession("immersive-ar", {
    requiredFeatures: ["hand-tracking"],
    optionalFeatures: ["local-floor"],
  });
  if (gl.makeXRCompatible) await gl.makeXRCompatible();
  xr.updateRenderState({ baseLayer: new XRWebGLLayer(xr, gl) });
  let space;
  try {
    space = await xr.requestReferenceSpace("local-floor");
  } catch (e) {
    space = await xr.requestReferenceSpace("local");
  }
  $("message").textContent = "pinch with your left hand where the robot's base should stand";
  const onFrame = (t, frame) => {
    xr.requestAnimationFrame(onFrame);
    const viewer = frame.getViewerPose(space);
    for (const src of xr.inputSources) {
      if (!src.hand) continue;
      const tip = frame.getJointPose(src.hand.get("index-finger-tip"), space);
      const thumb = frame.getJointPose(src.hand.get("thumb-tip"), space);
      if (!tip || !thumb) continue;
      const pinch = distance(tip, thumb);
      if (src.handedness === "left") {
        const pinched = pinch < 0.02;
        if (pinched && !state.leftPinched) {
          if (!state.xrFromBase && viewer) {
            // Place the base under the pinch, its x along the viewer's heading.
            const v = viewer.transform.matrix;
            const yaw = Math.atan2(v[10], -v[8]);
            const p = tip.transform.position;
            state.xrFromBase = mat4.multiply(mat4.translation(p.x, 0, p.z), mat4.multiply(rotationY(yaw), Z_UP_TO_Y_UP));
            $("message").textContent = "calibrated: the twin follows your right hand";
          } else if (state.xrFromBase) {
            send({ type: "command", command: state.recording ? "stop" : "start" });
          }
        }
        state.leftPinched = pinched;
      } else if (src.handedness === "right" && state.xrFromBase && !state.inFlight) {
        const palm = frame.getJointPose(src.hand.get("middle-finger-metacarpal"), space);
        if (!palm) continue;
        const baseFromPalm = mat4.multiply(invertRigid(state.xrFromBase), palm.transform.matrix);
        state.inFlight = true;
        send({ type: "hand", seq: state.seq++, palm: pose7(mat4.multiply(baseFromPalm, PALM_FROM_GRIPPER)), pinch_m: pinch });
      }
    }
    if (!viewer) return;
    const layer = xr.renderState.baseLayer;
    gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!state.xrFromBase) return;
    for (const view of viewer.views) {
      const vp = layer.getViewport(view);
      gl.viewport(vp.x, vp.y, vp.width, vp.height);
      renderer.drawView(mat4.multiply(view.projectionMatrix, mat4.multiply(view.transform.inverse.matrix, state.xrFromBase)));
    }
  };
  xr.requestAnimationFrame(onFrame);
  xr.addEventListener("end", () => {
    $("message").textContent = "AR session ended";
  });
}

async function main() {
  const canvas = $("canvas");
  let renderer;
  try {
    renderer = new Renderer(canvas, { xr: true });
  } catch (e) {
    $("message").textContent = e.message;
    return;
  }
  const r = await fetch("/api/session");
  const session = await r.json();
  state.session = session;
  build(renderer, session);
  setLinks(session.links, mat4.identity());
  showStatus(session.status);
  const camera = new OrbitCamera(canvas);
  const loop = () => {
    renderer.render(camera);
    document.body.dataset.frames = String(Number(document.body.dataset.frames || 0) + 1);
    requestAnimationFrame(loop);
  };
  requestAnimationFrame(loop);
  connect(() => mat4.identity());
  for (const [id, command] of [["record", "start"], ["stop", "stop"], ["save", "save"], ["discard", "discard"]]) {
    $(id).addEventListener("click", () => send({ type: "command", command }));
  }
  const supported = await arSupported();
  document.body.dataset.xr = supported ? "available" : "unavailable";
  if (supported) {
    $("xr-status").textContent = "WebXR immersive AR is available.";
    $("start-ar").disabled = false;
    $("start-ar").addEventListener("click", () =>
      startXR(renderer).catch((e) => {
        $("message").textContent = `AR failed to start: ${e.message}`;
      }),
    );
  } else {
    $("xr-status").textContent = window.isSecureContext
      ? "WebXR immersive AR is not available in this browser: open this page in a headset's browser (Quest, Vision Pro)."
      : "WebXR immersive AR is not available: the page is not a secure context (use https, or http://localhost with port forwarding).";
  }
}

main();
