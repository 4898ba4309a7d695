// The review page: replays each candidate on the robot in its scene, next to
// the original demonstration's end-effector path, and sends the user's
// decisions to the server, which saves each one at once. Link poses come
// from the server (the project's forward kinematics); this page only draws.

import { Renderer, OrbitCamera, geometry, mat4, arSupported, startAR, shapeGeometry } from "/assets/common/renderer.js";

const $ = (id) => document.getElementById(id);

const COLORS = {
  candidate: [0.12, 0.44, 0.82, 1],
  demo: [0.94, 0.54, 0.11, 1],
  key: [0.75, 0.09, 0.48, 1],
  goal: [0.14, 0.64, 0.35, 0.55],
  waypoint: [0.45, 0.3, 0.75, 0.55],
  obstacle: [0.66, 0.56, 0.45, 1],
  taskObject: [0.92, 0.7, 0.15, 1],
  ee: [0.12, 0.44, 0.82, 1],
};

const state = {
  session: null,
  index: 0,
  candidate: null,
  step: 0,
  playing: true,
  lastTime: null,
  clock: 0,
  links: [], // per drawn link: [{item, origin}]
  candItems: [],
  busy: false,
  finished: false,
  frames: 0,
};

async function api(path, body) {
  const init = body === undefined ? {} : {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
  };
  const r = await fetch(path, init);
  const v = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(v.error || `${r.status} ${r.statusText}`);
  return v;
}

function buildStatic(r, session) {
  // Floor grid (z = 0), 4 m square, 0.25 m cells.
  const grid = [];
  for (let k = -8; k <= 8; k++) {
    const v = k * 0.25;
    grid.push(-2, v, 0, 2, v, 0, v, -2, 0, v, 2, 0);
  }
  r.addSegments(grid, [0.7, 0.72, 0.76, 1]);
  // Scene objects.
  for (const o of session.scene.objects) {
    const g = shapeGeometry(o);
    if (!g) continue;
    const it = r.add(g, o.task_object ? COLORS.taskObject : COLORS.obstacle);
    it.matrix = mat4.fromPose(o.origin);
  }
  for (const p of session.scene.goals) {
    r.add(geometry.sphere(0.025), COLORS.goal).matrix = mat4.translation(...p);
  }
  for (const p of session.scene.waypoints) {
    r.add(geometry.sphere(0.02), COLORS.waypoint).matrix = mat4.translation(...p);
  }
  // The demonstration's end-effector path and key poses.
  const demo = session.demo;
  r.addPath(demo.ee_path, COLORS.demo, 0.005);
  for (const k of demo.key_poses) {
    const p = demo.ee_path[k];
    if (p) r.add(geometry.sphere(0.014), COLORS.demo).matrix = mat4.translation(...p);
  }
  // The robot's links: shapes in link frames.
  state.links = session.robot.links.map((link) =>
    link.shapes
      .map((s) => {
        const g = shapeGeometry(s);
        if (!g) return null;
        const rgba = s.rgba.slice();
        return { item: r.add(g, rgba), origin: mat4.fromPose(s.origin) };
      })
      .filter(Boolean),
  );
}

function setRobotPose(step) {
  const c = state.candidate;
  if (!c) return;
  const row = c.poses[Math.min(step, c.poses.length - 1)];
  state.links.forEach((shapes, li) => {
    const linkM = mat4.fromPose(row, 7 * li);
    for (const s of shapes) s.item.matrix = mat4.multiply(linkM, s.origin);
  });
  const p = c.ee_path[Math.min(step, c.ee_path.length - 1)];
  if (state.eeMarker && p) state.eeMarker.matrix = mat4.translation(...p);
}

function decisionOf(i) {
  return state.session.candidates[i].decision;
}

function updatePanel() {
  const s = state.session;
  const counts = s.counts;
  $("counter").textContent =
    `candidate ${state.index + 1} of ${counts.total} · decided ${counts.decided} · accepted ${counts.accepted}`;
  const c = s.candidates[state.index];
  $("cand-title").textContent = `Candidate ${state.index + 1}: ${c.id}`;
  $("cand-info").textContent = `${c.steps} steps, ${c.duration_s.toFixed(2)} s`;
  const rules = $("rules");
  if (c.rules) {
    rules.textContent = c.rules.accepted
      ? "rule-based check: passes"
      : `rule-based check would reject: ${c.rules.reasons.join("; ")}`;
    rules.className = c.rules.accepted ? "rules" : "rules fail";
  } else {
    rules.textContent = "";
  }
  const d = c.decision;
  const v = $("verdict");
  v.hidden = !d;
  v.className = d || "";
  v.textContent = d ? d : "";
  const chips = $("chips");
  chips.replaceChildren(
    ...s.candidates.map((cc, i) => {
      const li = document.createElement("li");
      li.textContent = String(i + 1);
      li.title = `${cc.id}: ${cc.decision || "undecided"}`;
      li.className = [cc.decision || "", i === state.index ? "current" : ""].join(" ").trim();
      li.dataset.index = String(i);
      li.addEventListener("click", () => show(i));
      return li;
    }),
  );
  $("finish").disabled = state.finished || counts.decided < counts.total;
  for (const id of ["accept", "reject"]) $(id).disabled = state.finished;
  document.body.dataset.decided = String(counts.decided);
  document.body.dataset.accepted = String(counts.accepted);
}

function updateTime() {
  const c = state.candidate;
  if (!c) return;
  $("scrub").value = String(state.step);
  $("time").textContent = `t = ${c.times_s[state.step].toFixed(2)} s (step ${state.step + 1} of ${c.times_s.length})`;
}

async function show(i) {
  const n = state.session.candidates.length;
  state.index = ((i % n) + n) % n;
  updatePanel();
  const want = state.index;
  const c = await api(`/api/candidates/${want}`);
  if (want !== state.index) return; // a later show() won
  for (const it of state.candItems) it.remove();
  state.candItems = [];
  state.candidate = c;
  const r = state.renderer;
  state.candItems.push(r.addPath(c.ee_path, COLORS.candidate, 0.006));
  for (const k of c.key_poses) {
    const p = c.ee_path[k];
    if (p) {
      const it = r.add(geometry.sphere(0.018), COLORS.key);
      it.matrix = mat4.translation(...p);
      state.candItems.push(it);
    }
  }
  state.eeMarker = r.add(geometry.sphere(0.012), COLORS.ee);
  state.candItems.push(state.eeMarker);
  state.step = 0;
  state.clock = 0;
  $("scrub").max = String(c.times_s.length - 1);
  setRobotPose(0);
  updateTime();
  document.body.dataset.shown = String(state.index);
}

function nextUndecided(from) {
  const cs = state.session.candidates;
  for (let k = 1; k <= cs.length; k++) {
    const j = (from + k) % cs.length;
    if (!cs[j].decision) return j;
  }
  return null;
}

async function decide(decision) {
  if (state.busy || state.finished) return;
  state.busy = true;
  const i = state.index;
  try {
    const v = await api("/api/decision", { index: i, decision });
    state.session.candidates[i].decision = v.decision;
    state.session.counts = v.counts;
    $("message").textContent = `candidate ${i + 1} ${v.decision}`;
    const next = nextUndecided(i);
    if (next !== null) await show(next);
    else updatePanel();
    if (next === null) $("message").textContent = "all candidates decided: Finish writes the accepted ones";
  } catch (e) {
    $("message").textContent = `not saved: ${e.message}`;
  } finally {
    state.busy = false;
  }
}

async function finish() {
  if (state.finished) return;
  try {
    const v = await api("/api/finish", {});
    state.finished = true;
    $("message").textContent = `wrote ${v.output}: ${v.accepted} of ${v.reviewed} accepted. You can close this tab.`;
    document.body.dataset.finished = "1";
    updatePanel();
  } catch (e) {
    $("message").textContent = `not finished: ${e.message}`;
  }
}

function togglePlay() {
  state.playing = !state.playing;
  $("play").textContent = state.playing ? "Pause" : "Play";
}

// Advances the replay to time `now` (ms); used by the page and the AR session.
function tick(now) {
  const c = state.candidate;
  if (c && state.playing && state.lastTime !== null) {
    state.clock += (now - state.lastTime) / 1000;
    const end = c.times_s[c.times_s.length - 1];
    // Loop, with a short pause at the end.
    if (state.clock > end + 0.8) state.clock = 0;
    let s = state.step;
    if (state.clock < c.times_s[s]) s = 0;
    while (s + 1 < c.times_s.length && c.times_s[s + 1] <= state.clock) s++;
    if (s !== state.step) {
      state.step = s;
      setRobotPose(s);
      updateTime();
    }
  }
  state.lastTime = now;
}

function frame(now) {
  requestAnimationFrame(frame);
  tick(now);
  const c = state.candidate;
  state.renderer.render(state.camera);
  state.frames++;
  if (c && state.frames > 2) document.body.dataset.ready = "1";
}

async function main() {
  let session;
  try {
    session = await api("/api/session");
  } catch (e) {
    $("counter").textContent = `cannot load the review: ${e.message}`;
    return;
  }
  state.session = session;
  state.finished = !!session.finished;
  $("title").textContent = session.title;
  const notes = $("notes");
  for (const n of session.notes) {
    const li = document.createElement("li");
    li.textContent = n;
    notes.appendChild(li);
  }
  let r;
  try {
    r = new Renderer($("canvas"), { xr: true });
  } catch (e) {
    $("counter").textContent = `cannot draw: ${e.message}`;
    document.body.dataset.error = e.message;
    return;
  }
  state.renderer = r;
  state.camera = new OrbitCamera($("canvas"));
  buildStatic(r, session);
  window.arcadeReview = state; // for tests and the console
  $("prev").addEventListener("click", () => show(state.index - 1));
  $("next").addEventListener("click", () => show(state.index + 1));
  $("play").addEventListener("click", togglePlay);
  $("accept").addEventListener("click", () => decide("accepted"));
  $("reject").addEventListener("click", () => decide("rejected"));
  $("finish").addEventListener("click", finish);
  $("scrub").addEventListener("input", (e) => {
    state.step = Number(e.target.value);
    const c = state.candidate;
    if (c) state.clock = c.times_s[state.step];
    if (state.playing) togglePlay();
    setRobotPose(state.step);
    updateTime();
  });
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement && e.key !== "a" && e.key !== "r") return;
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === "a") decide("accepted");
    else if (e.key === "r") decide("rejected");
    else if (e.key === "ArrowLeft") show(state.index - 1);
    else if (e.key === "ArrowRight") show(state.index + 1);
    else if (e.key === " ") togglePlay();
    else return;
    e.preventDefault();
  });
  if (await arSupported()) {
    const b = $("ar");
    b.hidden = false;
    b.addEventListener("click", async () => {
      try {
        await startAR(r, tick);
      } catch (e) {
        $("message").textContent = `AR did not start: ${e.message}`;
      }
    });
  }
  const first = nextUndecided(session.candidates.length - 1);
  await show(first === null ? 0 : first);
  requestAnimationFrame(frame);
}

main();
