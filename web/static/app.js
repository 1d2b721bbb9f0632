// The AVSN live view: one WebSocket, one JSON update per rendered frame; read-only.
"use strict";
window.avsnUpdates = 0;  // updates received (the browser test reads it)
const IMAGES = ["fisheye", "map", "window", "fused0", "fused1", "fused2", "heatmap"];

// Each frame is decoded off-screen and swapped in whole, so a busy browser shows the last decoded
// frame instead of a blank one; while a decode runs, only the newest frame waits behind it.
const waiting = {};  // key -> newest data URL not yet decoded
const decoding = {};  // key -> true while a decode runs

function swapIn(key, url) {
  if (decoding[key]) { waiting[key] = url; return; }
  decoding[key] = true;
  const next = new Image();
  next.id = key;
  next.alt = document.getElementById(key).alt;
  next.src = url;
  next.decode()
    .then(() => document.getElementById(key).replaceWith(next))
    .catch((err) => console.warn("frame for " + key + " did not decode:", err))
    .finally(() => {
      decoding[key] = false;
      const newest = waiting[key];
      delete waiting[key];
      if (newest) swapIn(key, newest);
    });
}

function show(u) {
  for (const key of IMAGES) {
    if (u.images[key]) swapIn(key, "data:image/jpeg;base64," + u.images[key]);
  }
  document.getElementById("sel").textContent = u.selected_window;
  document.getElementById("run").textContent = "run " + u.run_id + " (" + u.clock + ")";
  const f = u.blocks.r1_observation || u.blocks.robot_state;
  document.getElementById("frame").textContent = f ? "frame " + f.frame_id : "";
  const table = document.getElementById("reward");
  table.innerHTML = "";
  if (u.reward) {
    for (const [name, value] of Object.entries(u.reward)) {
      const row = table.insertRow();
      row.insertCell().textContent = name;
      const v = row.insertCell();
      v.textContent = value.toFixed(4);
      v.className = "v";
    }
  }
  document.getElementById("status").textContent = u.status;
}

function connect() {
  const conn = document.getElementById("conn");
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onopen = () => { conn.textContent = "live"; conn.className = "ok"; };
  ws.onmessage = (ev) => { window.avsnUpdates += 1; show(JSON.parse(ev.data)); };
  ws.onclose = () => { conn.textContent = "disconnected, retrying"; conn.className = "bad"; setTimeout(connect, 1000); };
}
connect();
