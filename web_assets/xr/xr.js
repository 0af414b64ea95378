// The headset page (app/xr/node.py): an immersive WebXR session with hand tracking; every XR frame the
// 25 joint positions and the wrist pose of each tracked hand go to the server on /ws, which publishes
// their angles as a glove does. The page shows the engagement state; in the session, each tracked
// joint as a dot (amber while calibrating, green engaged, white disengaged) and two buttons in front
// of the operator, placed where the session starts, that an index fingertip pokes: ENGAGE (green) and
// STOP (red; it always works). A poke counts when a fingertip comes within POKE_M of a button's centre,
// once, until every fingertip is RELEASE_M away again. Above each tracked hand the robot's commanded
// feature points (cyan) and measured ones (grey), as the server sends them in the wrist's frame.
"use strict";

const $ = (id) => document.getElementById(id);
const SIDES = ["left", "right"];
const COLORS = { calibrating: [1, 0.7, 0.3, 1], engaged: [0.3, 0.9, 0.4, 1], disengaged: [0.9, 0.9, 0.9, 1] };
const INDEX_TIP = 9; // of the 25 WebXR joints
const POKE_M = 0.03, RELEASE_M = 0.06, BUTTON_M = 0.06; // poke and release distances, button size [m]
// where the session puts the buttons, from the viewer: ahead, below the eyes, either side [m]
const AHEAD_M = 0.4, BELOW_M = 0.25, APART_M = 0.1;
// the page's XR state, for a look from the console (and the tests): button centres, fingertips
window.handmapXr = { buttons: null, tips: {}, frames: 0, robot: {} }; // frames: XR frames sent; robot: the
// newest {side: {commanded, measured}} feature points [x, y, z, ...] in that hand's wrist frame
let socket = null;
let status = null; // the server's newest {hands: {side: {calibrating, published, engaged}}, locked}
const joints = new Float32Array(25 * 16); // one hand's joint poses, column-major 4x4 each

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/ws`);
  socket.onopen = () => {
    $("enter").disabled = !navigator.xr;
    if (!navigator.xr) {
      $("notice").textContent = window.isSecureContext ? "this browser has no WebXR: open the page in a headset's browser"
        : "WebXR needs a secure page: https:// (handmap serves it off loopback) or http://localhost";
    }
    show();
  };
  socket.onclose = (event) => {
    $("state").textContent = "DISCONNECTED";
    $("notice").textContent = event.reason || "the connection to handmap closed; reload to reconnect";
    for (const id of ["enter", "engage", "disengage"]) $(id).disabled = true;
  };
  socket.onmessage = (event) => {
    const message = JSON.parse(event.data);
    if (message.type === "status") { status = message; show(); }
    else if (message.type === "robot") window.handmapXr.robot = message.hands;
    else if (message.type === "notice") $("notice").textContent = message.text;
  };
}

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

function engaged() {
  return status !== null && SIDES.some((side) => status.hands[side].engaged === true);
}

function show() {
  if (status === null) { $("state").textContent = "CONNECTED"; return; }
  const known = SIDES.filter((side) => status.hands[side].engaged !== null);
  $("state").textContent = known.length === 0 ? "NO MAPPER" : engaged() ? "ENGAGED" : "DISENGAGED";
  for (const side of SIDES) {
    const hand = status.hands[side];
    const state = hand.engaged === null ? "no mapper" : hand.engaged ? "engaged" : "disengaged";
    const calibrating = hand.calibrating ? `, calibrating: hold it open (${hand.calibrating} frames)` : "";
    $(`hand-${side}`).textContent = `${side}: ${state}, ${hand.published} sent${calibrating}`;
  }
  $("engage").disabled = known.length === 0 || engaged() || status.locked;
  $("disengage").disabled = !engaged(); // stopping is always allowed
  $("lock").hidden = !status.locked;
}

// ----------------------------------------------------------------------------- drawing (WebGL 2)

const VERTEX = `#version 300 es
in vec3 p; uniform mat4 pv; uniform float size;
void main() { gl_Position = pv * vec4(p, 1.0); gl_PointSize = size; }`;
const FRAGMENT = `#version 300 es
precision mediump float; uniform vec4 color; out vec4 o;
void main() { o = color; }`;

function program(gl) {
  const make = (kind, text) => {
    const shader = gl.createShader(kind);
    gl.shaderSource(shader, text);
    gl.compileShader(shader);
    return shader;
  };
  const p = gl.createProgram();
  gl.attachShader(p, make(gl.VERTEX_SHADER, VERTEX));
  gl.attachShader(p, make(gl.FRAGMENT_SHADER, FRAGMENT));
  gl.linkProgram(p);
  return p;
}

function multiply(a, b) { // column-major 4x4: a * b
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[4 * k + r] * b[4 * c + k];
      out[4 * c + r] = s;
    }
  }
  return out;
}

function place(viewer) { // the buttons' centres and axes, from the viewer's pose at the session's start
  const m = viewer.transform.matrix;
  const eye = [m[12], m[13], m[14]];
  const flat = Math.hypot(m[8], m[10]) || 1;
  const forward = [-m[8] / flat, 0, -m[10] / flat]; // the view's -z, level
  const right = [-forward[2], 0, forward[0]];
  const at = (side) => eye.map((e, i) => e + AHEAD_M * forward[i] + side * APART_M / 2 * right[i] - (i === 1 ? BELOW_M : 0));
  return { engage: at(-1), stop: at(1), right, up: [0, 1, 0] };
}

function quad(out, offset, centre, right, up) { // two triangles, BUTTON_M square, facing the viewer
  const h = BUTTON_M / 2;
  const corner = (a, b) => centre.map((c, i) => c + a * h * right[i] + b * h * up[i]);
  [[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]].forEach(([a, b], k) => out.set(corner(a, b), offset + 3 * k));
}

function distance(a, b) { return Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); }

// ----------------------------------------------------------------------------- the XR session

async function enter() {
  const mode = (await navigator.xr.isSessionSupported("immersive-ar")) ? "immersive-ar" : "immersive-vr";
  const session = await navigator.xr.requestSession(mode, {
    requiredFeatures: ["hand-tracking"], optionalFeatures: ["local-floor"],
  });
  const gl = $("view").getContext("webgl2", { xrCompatible: true });
  await gl.makeXRCompatible();
  session.updateRenderState({ baseLayer: new XRWebGLLayer(session, gl) });
  let space;
  try { space = await session.requestReferenceSpace("local-floor"); }
  catch { space = await session.requestReferenceSpace("local"); }
  const shader = program(gl);
  const buffer = gl.createBuffer();
  const points = new Float32Array(2 * 25 * 3);
  const quads = new Float32Array(2 * 6 * 3);
  const robot = new Float32Array(26 * 3);
  let armed = true; // a poke counts once, until every fingertip has left the buttons
  $("enter").disabled = true;
  session.addEventListener("end", () => {
    window.handmapXr.buttons = null; // the next session places them anew
    $("enter").disabled = !socket || socket.readyState !== WebSocket.OPEN;
  });

  function onFrame(time, frame) {
    session.requestAnimationFrame(onFrame);
    const hands = {};
    const wrists = {}; // side -> its wrist pose this frame (column-major 4x4)
    const tips = [];
    let count = 0;
    for (const source of session.inputSources) {
      if (!source.hand || !SIDES.includes(source.handedness)) continue;
      if (!frame.fillPoses(source.hand.values(), space, joints)) continue; // not tracked this frame
      const positions = [];
      for (let j = 0; j < 25; j++) {
        positions.push(joints[16 * j + 12], joints[16 * j + 13], joints[16 * j + 14]);
        points.set(joints.subarray(16 * j + 12, 16 * j + 15), 3 * count++);
      }
      hands[source.handedness] = { joints: positions, wrist: Array.from(joints.subarray(0, 16)) };
      wrists[source.handedness] = joints.slice(0, 16);
      tips.push(positions.slice(3 * INDEX_TIP, 3 * INDEX_TIP + 3));
      window.handmapXr.tips[source.handedness] = tips[tips.length - 1];
    }
    send({ type: "frame", t: time / 1000, sent: Date.now() / 1000, frame: window.handmapXr.frames++, hands });
    const pose = frame.getViewerPose(space);
    if (!pose) return;
    const buttons = window.handmapXr.buttons || (window.handmapXr.buttons = place(pose));
    poke(buttons, tips);
    draw(pose, buttons, count, wrists);
  }

  function poke(buttons, tips) {
    const near = (centre, d) => tips.some((tip) => distance(tip, centre) < d);
    if (armed && near(buttons.stop, POKE_M)) { send({ type: "engage", engaged: false }); armed = false; }
    else if (armed && near(buttons.engage, POKE_M)) { send({ type: "engage", engaged: true }); armed = false; }
    else if (!near(buttons.stop, RELEASE_M) && !near(buttons.engage, RELEASE_M)) armed = true;
  }

  function place_robot(points, wrist) { // wrist-frame points -> robot (Float32Array), in the reference space
    const n = Math.min(points.length / 3, 26);
    for (let i = 0; i < n; i++) {
      const [x, y, z] = points.slice(3 * i, 3 * i + 3);
      for (let r = 0; r < 3; r++) robot[3 * i + r] = wrist[r] * x + wrist[4 + r] * y + wrist[8 + r] * z + wrist[12 + r];
    }
    return n;
  }

  function draw(pose, buttons, count, wrists) {
    const layer = session.renderState.baseLayer;
    gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
    gl.clearColor(0, 0, 0, mode === "immersive-ar" ? 0 : 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const calibrating = status !== null && SIDES.some((side) => status.hands[side].calibrating > 0);
    const color = calibrating ? COLORS.calibrating : engaged() ? COLORS.engaged : COLORS.disengaged;
    quad(quads, 0, buttons.engage, buttons.right, buttons.up);
    quad(quads, 18, buttons.stop, buttons.right, buttons.up);
    gl.useProgram(shader);
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    const at = gl.getAttribLocation(shader, "p");
    gl.enableVertexAttribArray(at);
    gl.uniform1f(gl.getUniformLocation(shader, "size"), 8);
    const paint = (data, colour, kind, n) => {
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.DYNAMIC_DRAW);
      gl.vertexAttribPointer(at, 3, gl.FLOAT, false, 0, 0);
      gl.uniform4fv(gl.getUniformLocation(shader, "color"), colour);
      gl.drawArrays(kind, 0, n);
    };
    for (const view of pose.views) {
      const v = layer.getViewport(view);
      gl.viewport(v.x, v.y, v.width, v.height);
      const pv = multiply(view.projectionMatrix, view.transform.inverse.matrix);
      gl.uniformMatrix4fv(gl.getUniformLocation(shader, "pv"), false, pv);
      paint(quads.subarray(0, 18), engaged() ? [0.2, 0.4, 0.2, 1] : [0.2, 0.8, 0.3, 1], gl.TRIANGLES, 6);
      paint(quads.subarray(18), [0.85, 0.15, 0.15, 1], gl.TRIANGLES, 6);
      if (count > 0) paint(points.subarray(0, 3 * count), color, gl.POINTS, count);
      for (const side of Object.keys(wrists)) {
        const drawn = window.handmapXr.robot[side] || {};
        for (const [kind, colour] of [["measured", [0.6, 0.6, 0.6, 1]], ["commanded", [0.2, 0.85, 0.95, 1]]]) {
          if (!drawn[kind]) continue;
          const n = place_robot(drawn[kind], wrists[side]);
          paint(robot.subarray(0, 3 * n), colour, gl.POINTS, n);
        }
      }
    }
  }
  session.requestAnimationFrame(onFrame);
}

$("enter").addEventListener("click", () => enter().catch((e) => { $("notice").textContent = `XR: ${e.message}`; }));
$("engage").addEventListener("click", () => send({ type: "engage", engaged: true }));
$("disengage").addEventListener("click", () => send({ type: "engage", engaged: false }));
$("unlock").addEventListener("click", () => send({ type: "passcode", code: $("passcode").value }));
document.addEventListener("keydown", (event) => { // as the dashboard: Esc stops every hand
  if (event.key === "Escape") send({ type: "engage", engaged: false });
});
connect();
