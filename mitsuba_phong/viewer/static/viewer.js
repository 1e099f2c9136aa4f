// The viewer's page: controls from the server's state, frames from its
// WebSocket (4 bytes seq, 4 bytes spp, then a JPEG), decoded off the main
// thread (createImageBitmap) and drawn into the #frame canvas. No build step.
"use strict";

const token = new URLSearchParams(location.search).get("token");
const ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
ws.binaryType = "arraybuffer";
const frame = document.getElementById("frame");
const canvas = frame.getContext("2d");
let drawn = Promise.resolve();  // frames decode as they come and are drawn in that order
const status = document.getElementById("status");
// what tests and the benchmark read: latency = input to the frame drawn (and to
// its message received), per seq
const stats = window.viewerStats = { latencies: [], frames: 0, seq: 0, sent: 0, spp: 0, state: null, errors: [], saved: null };
let seq = 0;
const sentAt = new Map();
let state = null;

function send(message) {
  if (ws.readyState !== WebSocket.OPEN) return;
  message.seq = stats.sent = ++seq;
  sentAt.set(seq, performance.now());
  if (status.classList.contains("error")) show("");
  ws.send(JSON.stringify(message));
}

function show(text, error) {
  status.textContent = text;
  status.className = error ? "error" : "";
}

// ------------------------------------------------------------ colours: linear <-> sRGB hex
const oetf = (x) => (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055);
const eotf = (v) => (v <= 0.04045 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4));
function toHex(rgb, scale) {
  return "#" + rgb.map((x) => Math.round(255 * Math.min(1, Math.max(0, oetf(x / scale))))
    .toString(16).padStart(2, "0")).join("");
}
function fromHex(hex, scale) {
  return [1, 3, 5].map((i) => scale * eotf(parseInt(hex.slice(i, i + 2), 16) / 255));
}

// ------------------------------------------------------------ controls
function element(tag, attributes, parent) {
  const e = document.createElement(tag);
  Object.assign(e, attributes);
  if (parent) parent.appendChild(e);
  return e;
}

function sliderValue(c, position) {  // slider position 0..1000 -> value
  const t = position / 1000;
  return c.log ? Math.exp(Math.log(c.minimum) + t * (Math.log(c.maximum) - Math.log(c.minimum)))
    : c.minimum + t * (c.maximum - c.minimum);
}
function sliderPosition(c, value) {
  const t = c.log ? (Math.log(Math.max(value, c.minimum)) - Math.log(c.minimum)) /
    (Math.log(c.maximum) - Math.log(c.minimum)) : (value - c.minimum) / (c.maximum - c.minimum);
  return Math.round(1000 * Math.min(1, Math.max(0, t)));
}

function buildControls(controls) {
  const box = document.getElementById("controls");
  box.querySelectorAll(".control").forEach((e) => e.remove());
  for (const c of controls) {
    const div = element("div", { className: "control" }, box);
    element("label", { textContent: c.key }, div);
    const inputs = element("div", { className: "inputs" }, div);
    if (c.kind === "float") {
      const range = element("input", { type: "range", name: c.key, min: 0, max: 1000, step: 1 }, inputs);
      const number = element("input", { type: "number", name: c.key, step: "any" }, inputs);
      range.addEventListener("input", () => {
        const v = sliderValue(c, Number(range.value));
        number.value = v.toPrecision(4);
        send({ set: { [c.key]: v } });
      });
      number.addEventListener("change", () => {
        range.value = sliderPosition(c, Number(number.value));
        send({ set: { [c.key]: Number(number.value) } });
      });
    } else if (c.kind === "colour") {
      const picker = element("input", { type: "color", name: c.key }, inputs);
      picker.addEventListener("input", () => send({ set: { [c.key]: fromHex(picker.value, c.scale) } }));
    } else {  // position, camera: three numbers (the camera's origin)
      for (let i = 0; i < 3; i++) {
        const number = element("input", { type: "number", name: c.key, step: "any" }, inputs);
        number.dataset.index = i;
        number.addEventListener("change", () => send({ set: { [c.key]: vectorOf(c.key) } }));
      }
    }
  }
}

function vectorOf(key) {
  return [...document.querySelectorAll(`input[name="${key}"]`)].map((e) => Number(e.value));
}

function updateControls(controls) {
  for (const c of controls) {
    const inputs = document.querySelectorAll(`input[name="${CSS.escape(c.key)}"]`);
    for (const input of inputs) {
      if (input === document.activeElement) continue;  // the user is moving it
      if (c.kind === "float") {
        input.value = input.type === "range" ? sliderPosition(c, c.value) : Number(c.value.toPrecision(6));
      } else if (c.kind === "colour") {
        input.value = toHex(c.value, c.scale);
      } else {
        input.value = Number(c.value[input.dataset.index].toPrecision(6));
      }
    }
  }
}

function buildChoices(s) {
  const switches = document.getElementById("switches");
  switches.querySelectorAll("label").forEach((e) => e.remove());
  const split = document.getElementById("split");
  split.replaceChildren(element("option", { value: "", textContent: "off" }));
  for (const [name, sw] of Object.entries(s.switches)) {
    const label = element("label", { textContent: name + " " }, switches);
    const select = element("select", { name }, label);
    for (const choice of sw.choices) {
      element("option", { value: choice, textContent: choice, selected: choice === sw.value }, select);
      if (choice !== sw.value) {
        element("option", { value: JSON.stringify({ switch: name, choice }), textContent: `${name} = ${choice}` }, split);
      }
    }
    select.addEventListener("change", () => send({ switch: { [name]: select.value } }));
  }
  split.value = s.split ? JSON.stringify(s.split) : "";
  const views = document.getElementById("views");
  views.querySelectorAll("label").forEach((e) => e.remove());
  for (const view of s.views) {
    const label = element("label", {}, views);
    const radio = element("input", { type: "radio", name: "view", value: view, checked: view === s.view }, label);
    label.append(" " + view);
    radio.addEventListener("change", () => send({ view }));
  }
}
document.getElementById("split").addEventListener("change", (event) => {
  send({ split: event.target.value ? JSON.parse(event.target.value) : null });
});
document.getElementById("save").addEventListener("click", () => send({ save: true }));

// ------------------------------------------------------------ orbit by dragging
function rotate(v, axis, angle) {  // Rodrigues: v about the unit axis
  const [x, y, z] = axis, c = Math.cos(angle), s = Math.sin(angle);
  const dot = x * v[0] + y * v[1] + z * v[2];
  const cross = [y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]];
  return v.map((vi, i) => vi * c + cross[i] * s + axis[i] * dot * (1 - c));
}
const normalize = (v) => { const n = Math.hypot(...v); return v.map((x) => x / n); };

let dragging = null;
frame.addEventListener("pointerdown", (event) => {
  dragging = { x: event.clientX, y: event.clientY };
  frame.setPointerCapture(event.pointerId);
});
frame.addEventListener("pointerup", () => { dragging = null; });
frame.addEventListener("pointermove", (event) => {
  if (!dragging || !state) return;
  const mode = document.querySelector('input[name="drag"]:checked').value;
  const camera = state.controls.find((c) => c.kind === "camera");
  const moved = state.controls.find((c) => c.kind === (mode === "camera" ? "camera" : "position"));
  if (!camera || !moved) return;
  const dx = event.clientX - dragging.x, dy = event.clientY - dragging.y;
  dragging = { x: event.clientX, y: event.clientY };
  const target = camera.target, up = normalize(camera.up);
  let v = moved.value.map((x, i) => x - target[i]);
  v = rotate(v, up, -dx * 0.01);
  const right = normalize([up[1] * v[2] - up[2] * v[1], up[2] * v[0] - up[0] * v[2], up[0] * v[1] - up[1] * v[0]]);
  const tilted = rotate(v, right, dy * 0.01);
  const height = tilted.reduce((sum, x, i) => sum + x * up[i], 0) / Math.hypot(...tilted);
  if (Math.abs(height) < 0.98) v = tilted;  // not over the pole
  moved.value = v.map((x, i) => x + target[i]);
  updateControls([moved]);
  send({ set: { [moved.key]: moved.value } });
});

// ------------------------------------------------------------ messages
ws.addEventListener("message", (event) => {
  if (typeof event.data !== "string") {
    const receivedAt = performance.now();
    const header = new DataView(event.data, 0, 8);
    const frameSeq = header.getUint32(0, true), spp = header.getUint32(4, true);
    const decoded = createImageBitmap(new Blob([event.data.slice(8)], { type: "image/jpeg" }));
    drawn = drawn.then(() => decoded).then((bitmap) => {
      if (frame.width !== bitmap.width || frame.height !== bitmap.height) {
        frame.width = bitmap.width;
        frame.height = bitmap.height;
      }
      canvas.drawImage(bitmap, 0, 0);
      bitmap.close();
      // every message this frame includes: the server merges those that come
      // while it renders, and the frame echoes only the last one's seq
      const now = performance.now();
      for (const [seq, at] of sentAt) {
        if (seq <= frameSeq) {
          stats.latencies.push({ seq, ms: now - at, received: receivedAt - at });
          sentAt.delete(seq);
        }
      }
      stats.frames++;
      stats.seq = frameSeq;
      stats.spp = spp;
      if (!status.classList.contains("error")) show(`${spp} spp`);
    }, (error) => {
      stats.errors.push(`a frame did not decode: ${error}`);
      show(`a frame did not decode: ${error}`, true);
    });
    return;
  }
  const message = JSON.parse(event.data);
  if (message.type === "state") {
    const keys = (s) => JSON.stringify([s.controls.map((c) => c.key), s.switches, s.views, s.view, s.split]);
    if (!state || keys(state) !== keys(message)) {
      buildControls(message.controls);
      buildChoices(message);
    }
    state = stats.state = message;
    updateControls(message.controls);
  } else if (message.type === "busy") {
    document.getElementById("busy").hidden = !message.on;
  } else if (message.type === "error") {
    stats.errors.push(message.message);
    show(message.message, true);
  } else if (message.type === "saved") {
    stats.saved = message.files;
    document.getElementById("saved").textContent = "saved " + message.files.join(", ");
    show("saved");
  }
});
ws.addEventListener("close", () => show("disconnected from the viewer", true));
