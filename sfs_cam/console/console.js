// sfs-cam shop console: a client of the queue and the lasers; the server owns everything.
"use strict";
const TOKEN = new URLSearchParams(location.search).get("token") || "";
const paths = {};      // job id -> its moves [x0, y0, x1, y1, lit, command]
let last = null;

function api(path, opts = {}) {
  const headers = Object.assign({}, opts.headers || {});
  if (TOKEN) headers["Authorization"] = "Bearer " + TOKEN;
  return fetch(path, Object.assign({}, opts, { headers })).then(async (r) => {
    const body = await r.json().catch(() => ({}));
    if (!r.ok) throw new Error(body.error || r.statusText);
    return body;
  });
}

function post(path, body) {
  return api(path, { method: "POST", headers: { "Content-Type": "application/json" },
                     body: JSON.stringify(body || {}) });
}

function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "onclick") e.onclick = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
}

function machineCard(m) {
  let card = document.getElementById("m-" + m.name);
  if (!card) {
    card = el("article", { class: "machine", id: "m-" + m.name });
    const reply = el("div", { class: "reply", id: "reply-" + m.name });
    const say = (p) => p.then((r) => { reply.textContent = r.result; })
                        .catch((e) => { reply.textContent = "refused: " + e.message; });
    const motion = (what, body) => () => {
      if (confirm(`${what} on ${m.name}: the machine will move. Go on?`)) say(post(`/api/machines/${m.name}/${body.action}`,
        Object.assign({ confirm: true }, body)));
    };
    const step = el("select", { id: "step-" + m.name }, ...[0.1, 1, 10, 50].map((s) =>
      el("option", { value: s, text: s + " mm" })));
    step.value = "10";
    const jog = (dx, dy) => motion(`jog X${dx} Y${dy} × step`, { action: "jog", dx: dx * step.value,
                                    dy: dy * step.value, feed: 1500 });
    const cons = el("input", { id: "console-" + m.name, placeholder: "GRBL command (one line), ? ! ~" });
    cons.addEventListener("keydown", (ev) => {
      if (ev.key !== "Enter") return;
      const line = cons.value;
      const moves = /^\s*\$[HJ]/i.test(line) || (!/^\s*\$/.test(line) && /[XYZ]\s*[-+.\d]/i.test(line));
      if (moves && !confirm(`${line} moves ${m.name}. Send it?`)) return;
      say(post(`/api/machines/${m.name}/console`, { line, confirm: moves }));
      cons.value = "";
    });
    card.append(
      el("h2", {}, el("span", { text: m.name + " · " + m.machine }), el("span", { class: "state", id: "state-" + m.name })),
      el("div", { id: "where-" + m.name, class: "note" }),
      el("button", { class: "stop", id: "stop-" + m.name, text: "STOP",
                     onclick: () => say(post(`/api/machines/${m.name}/stop`)) }),
      el("div", { id: "job-" + m.name, class: "note" }),
      el("div", { class: "bar" }, el("div", { id: "bar-" + m.name })),
      el("canvas", { id: "draw-" + m.name, width: 600, height: 400 }),
      el("div", { class: "controls" },
         el("button", { class: "motion", text: "home", onclick: motion("home ($H)", { action: "home" }) }),
         el("button", { class: "motion", text: "unlock", onclick: () => {
           if (confirm(`unlock ${m.name} without homing ($X)? Its position may be wrong.`))
             say(post(`/api/machines/${m.name}/unlock`, { confirm: true }));
         } }),
         el("button", { class: "motion", id: "frame-" + m.name, text: "frame", onclick: () => {
           const jid = (last.queue.find((j) => j.laser === m.name) || {}).id;
           if (!jid) { reply.textContent = "no queued job to frame"; return; }
           motion(`frame job ${jid}`, { action: "frame", job: jid })();
         } }),
         "jog", step,
         el("button", { class: "motion", text: "←", onclick: jog(-1, 0) }),
         el("button", { class: "motion", text: "→", onclick: jog(1, 0) }),
         el("button", { class: "motion", text: "↑", onclick: jog(0, 1) }),
         el("button", { class: "motion", text: "↓", onclick: jog(0, -1) })),
      el("div", { class: "console" }, cons), reply);
    document.getElementById("machines").append(card);
    document.getElementById("stops").append(el("button", { class: "stop-all", id: "top-stop-" + m.name,
      text: "STOP " + m.name, onclick: () => say(post(`/api/machines/${m.name}/stop`)) }));
    const opt = el("option", { value: m.name, text: m.name });
    document.getElementById("upload-laser").append(opt);
  }
  const busy = m.job !== null;
  document.getElementById("state-" + m.name).textContent = m.state;
  document.getElementById("state-" + m.name).className = "state " + m.state.split(":")[0];
  document.getElementById("where-" + m.name).textContent =
    `X ${m.pos[0].toFixed(2)} Y ${m.pos[1].toFixed(2)} mm · feed ${m.feed ?? "–"} mm/min · planner free ` +
    `${m.planner_free ?? "–"}` + (m.error ? ` · ${m.error}` : "");
  const pct = m.total ? (100 * m.acked / m.total) : 0;
  document.getElementById("job-" + m.name).textContent = busy ?
    `job ${m.job}: ${m.acked}/${m.total} lines (${pct.toFixed(1)} %), contour ` +
    `${m.contour === null ? "–" : m.contour + 1}/${m.contours}, ${m.elapsed.toFixed(0)} s, ` +
    `${m.left === null ? "?" : m.left.toFixed(0)} s left` : "no job running";
  document.getElementById("bar-" + m.name).style.width = (busy ? pct : 0) + "%";
  card.querySelectorAll("button.motion, .console input").forEach((b) => { b.disabled = busy; });
  draw(m);
}

function draw(m) {
  const c = document.getElementById("draw-" + m.name);
  const g = c.getContext("2d");
  const [bw, bh] = m.bed;
  const s = Math.min(c.width / bw, c.height / bh);
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = "#999"; g.strokeRect(0, 0, bw * s, bh * s);
  const jid = m.job ?? (last && last.history.length ? null : null);
  if (jid !== null && jid !== undefined) {
    if (!paths[jid]) { paths[jid] = []; api(`/api/jobs/${jid}`).then((d) => { paths[jid] = d.path; }); }
    const done = m.executing;  // run by the controller, not only acknowledged
    for (const [x0, y0, x1, y1, lit, k] of paths[jid]) {
      if (!lit) continue;
      g.strokeStyle = k < done ? "#d50000" : "#bbb";
      g.beginPath(); g.moveTo(x0 * s, (bh - y0) * s); g.lineTo(x1 * s, (bh - y1) * s); g.stroke();
    }
  }
  g.fillStyle = "#1565c0";
  g.beginPath(); g.arc(m.pos[0] * s, (bh - m.pos[1]) * s, 4, 0, 2 * Math.PI); g.fill();
}

function jobRow(j, actions) {
  const tr = el("tr", { id: "job-row-" + j.id },
    el("td", { text: j.id }), el("td", { text: j.name }), el("td", { text: j.laser }),
    el("td", { class: "job-state", text: j.state }));
  if (actions) {
    tr.append(el("td", { text: `${j.acked}/${j.lines}` }), el("td", { class: "resume", text: j.resume_line }));
  } else {
    tr.append(el("td", { class: "message", text: j.message }));
  }
  const td = el("td");
  const act = (a) => el("button", { class: "job-" + a, text: a, onclick: () => post(`/api/jobs/${j.id}/${a}`)
    .catch((e) => alert(e.message)) });
  if (actions) {
    if (j.state !== "running") td.append(act("up"), act("down"));
    if (j.state === "queued" || j.state === "running") td.append(act("pause"));
    if (j.state === "paused" || j.state === "interrupted") td.append(act("resume"));
    if (j.state !== "cancelled") td.append(act("cancel"));
    if (j.state === "interrupted") td.append(act("retry"));
  } else {
    td.append(el("button", { text: "log", onclick: () => api(`/api/jobs/${j.id}`).then((d) => {
      document.getElementById("events").textContent = d.events.map(([t, k, m]) =>
        `${new Date(t * 1000).toLocaleTimeString()} ${k} ${m}`).join("\n");
    }) }));
    if (j.state === "failed" || j.state === "cancelled") td.append(act("retry"));
  }
  tr.append(td);
  return tr;
}

function renderRows(tbody, jobs, actions) {
  // a row is rebuilt only when its job changed; its buttons stay put while the operator aims
  const keep = new Map([...tbody.children].map((tr) => [tr.id, tr]));
  const rows = jobs.map((j) => {
    const sig = JSON.stringify([j.state, j.acked, j.resume_line, j.message, actions]);
    const old = keep.get("job-row-" + j.id);
    if (old && old.dataset.sig === sig) return old;
    const tr = jobRow(j, actions);
    tr.dataset.sig = sig;
    if (old && old.dataset.state === j.state) {  // same state: the same buttons, only the numbers change
      old.replaceChildren(...[...tr.children].slice(0, -1), old.lastElementChild);
      old.dataset.sig = sig;
      return old;
    }
    tr.dataset.state = j.state;
    return tr;
  });
  const same = rows.length === tbody.children.length && rows.every((tr, k) => tbody.children[k] === tr);
  if (!same) tbody.replaceChildren(...rows);
}

function render(s) {
  last = s;
  s.machines.forEach(machineCard);
  renderRows(document.querySelector("#queue tbody"), s.queue, true);
  renderRows(document.querySelector("#history tbody"), s.history.slice().reverse(), false);
}

function listen() {
  const link = document.getElementById("link");
  const src = new EventSource("/api/events" + (TOKEN ? "?token=" + encodeURIComponent(TOKEN) : ""));
  src.onopen = () => { link.textContent = "live"; link.className = "link live"; };
  src.onmessage = (ev) => render(JSON.parse(ev.data));
  src.onerror = () => { link.textContent = "reconnecting…"; link.className = "link lost"; };
}

document.getElementById("upload").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const form = new FormData();
  form.append("laser", document.getElementById("upload-laser").value);
  for (const f of document.getElementById("upload-files").files) form.append("files", f);
  const out = document.getElementById("upload-result");
  api("/api/jobs", { method: "POST", body: form })
    .then((r) => {
      out.textContent = "queued: job " + r.added.join(", "); out.className = "note";
      document.getElementById("upload-files").value = "";
    })
    .catch((e) => { out.textContent = e.message; out.className = "error"; });
});

listen();
