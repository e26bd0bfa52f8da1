// sfs-cam shop console: a client of the queue and the lasers; the server owns everything.
"use strict";
// The page gets the console's token embedded by the server (it is served only to the operator's
// session); every API call carries it in a header no other origin can add.
const TOKEN = document.querySelector('meta[name="sfs-token"]').content;
const paths = {};      // job id -> {path: [[x0, y0, x1, y1, lit, command]...], box}
const shown = {};      // laser name -> the job its drawing shows (kept after the job ends)
const zoomed = {};     // laser name -> drawing zoomed to the job's cuts
let last = null;

function api(path, opts = {}) {
  const headers = Object.assign({ "X-SFS-Token": TOKEN }, opts.headers || {});
  return fetch(path, Object.assign({}, opts, { headers })).then(async (r) => {
    const body = await r.json().catch(() => ({}));
    if (!r.ok) { const e = new Error(body.error || r.statusText); e.confirm = body.confirm; e.status = r.status; throw e; }
    return body;
  });
}

function post(path, body) {
  return api(path, { method: "POST", headers: { "Content-Type": "application/json" },
                     body: JSON.stringify(body || {}) });
}

// a command the server says needs confirmation: ask, with its reason, and send it again confirmed
function confirmed(path, body) {
  return post(path, body).catch((e) => {
    if (e.status !== 428) throw e;
    if (!confirm(e.message)) throw new Error("not sent");
    return post(path, Object.assign({}, body, { confirm: true }));
  });
}

function beep() {
  try {
    const a = new AudioContext(), o = a.createOscillator();
    o.connect(a.destination); o.frequency.value = 880; o.start(); o.stop(a.currentTime + 0.3);
  } catch (e) { /* no sound here */ }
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
    const held = el("div", { class: "held", id: "held-" + m.name, hidden: "" },
      el("span", { id: "held-text-" + m.name }),
      el("button", { id: "release-" + m.name, text: "release the queue", onclick: () => {
        if (confirm(`release the queue of ${m.name}? Its next queued job will start.`))
          say(post(`/api/machines/${m.name}/release`));
      } }));
    const notice = el("div", { class: "notice", id: "notice-" + m.name, hidden: "" },
      el("span", { id: "notice-text-" + m.name }),
      el("button", { id: "dismiss-" + m.name, text: "dismiss", onclick: () =>
        say(post(`/api/machines/${m.name}/dismiss`, { notice: Number(notice.dataset.id) })) }));
    const step = el("select", { id: "step-" + m.name }, ...[0.1, 1, 10, 50].map((s) =>
      el("option", { value: s, text: s + " mm" })));
    step.value = "10";
    // the step is read at the click, not when the card is built
    const jog = (dx, dy) => () => motion(`jog X${dx * step.value} Y${dy * step.value} mm`,
                                         { action: "jog", dx: dx * step.value, dy: dy * step.value, feed: 1500 })();
    const cons = el("input", { id: "console-" + m.name, placeholder: "GRBL command (one line), ? ! ~" });
    cons.addEventListener("keydown", (ev) => {
      if (ev.key !== "Enter") return;
      const line = cons.value;
      say(confirmed(`/api/machines/${m.name}/console`, { line }));  // the server reads it as GRBL does
      cons.value = "";
    });
    card.append(
      el("h2", {}, el("span", { text: m.name + " · " + m.machine }), el("span", { class: "state", id: "state-" + m.name })),
      el("div", { id: "where-" + m.name, class: "note" }),
      el("button", { class: "stop", id: "stop-" + m.name, text: "STOP",
                     onclick: () => say(post(`/api/machines/${m.name}/stop`)) }),
      held, notice,
      el("div", { id: "job-" + m.name, class: "note" }),
      el("div", { class: "bar" }, el("div", { id: "bar-" + m.name })),
      el("canvas", { id: "draw-" + m.name, width: 600, height: 400 }),
      el("label", { class: "note" }, Object.assign(el("input", { type: "checkbox", id: "zoom-" + m.name }),
        { onchange: (ev) => { zoomed[m.name] = ev.target.checked; draw(m); } }), " zoom to the job"),
      el("div", { class: "controls" },
         el("button", { class: "motion", text: "home", onclick: motion("home ($H)", { action: "home" }) }),
         el("button", { class: "motion", text: "unlock", onclick: () => {
           if (confirm(`unlock ${m.name} without homing ($X)? Its position may be wrong.`))
             say(post(`/api/machines/${m.name}/unlock`, { confirm: true }));
         } }),
         el("button", { class: "motion", id: "origin-" + m.name, text: "origin here", onclick: () => {
           if (confirm(`put ${m.name}'s work origin at the head (X${m.pos[0].toFixed(1)} Y${m.pos[1].toFixed(1)})? ` +
                       "Every job is then cut from there: the sheet's corner."))
             say(post(`/api/machines/${m.name}/origin`, { confirm: true }));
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
  const held = document.getElementById("held-" + m.name);
  held.hidden = !m.held;
  document.getElementById("held-text-" + m.name).textContent = m.held ? `queue held: ${m.held}` : "";
  const notice = document.getElementById("notice-" + m.name);
  if (String(m.notice_id) !== notice.dataset.id && m.notice) {
    if (notice.dataset.id !== undefined) { beep(); document.title = `${m.name}: ${m.notice.slice(0, 60)}`; }
  }
  notice.dataset.id = m.notice_id;
  notice.hidden = !m.notice;
  document.getElementById("notice-text-" + m.name).textContent = m.notice;
  document.getElementById("state-" + m.name).textContent = m.state;
  document.getElementById("state-" + m.name).className = "state " + m.state.split(":")[0];
  document.getElementById("where-" + m.name).textContent =
    `X ${m.pos[0].toFixed(2)} Y ${m.pos[1].toFixed(2)} mm · feed ${m.feed ?? "–"} mm/min · planner free ` +
    `${m.planner_free ?? "–"}` + (m.origin[0] || m.origin[1] ?
    ` · work origin X ${m.origin[0].toFixed(2)} Y ${m.origin[1].toFixed(2)}` : "") + (m.error ? ` · ${m.error}` : "");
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
  if (m.job !== null) shown[m.name] = { job: m.job, done: m.executing };  // what was cut stays drawn after a stop
  const view = shown[m.name];
  if (view && !paths[view.job]) {
    paths[view.job] = { path: [], box: null };
    api(`/api/jobs/${view.job}`).then((d) => { paths[view.job] = { path: d.path, box: d.cut_box }; });
  }
  const { path, box: jobBox } = view ? paths[view.job] : { path: [], box: null };
  // the job's moves are read from GRBL's reset state; the controller cuts them from its work origin
  const [wx, wy] = m.origin;
  const box = jobBox && [[jobBox[0][0] + wx, jobBox[0][1] + wy], [jobBox[1][0] + wx, jobBox[1][1] + wy]];
  // the whole bed, or the job's cuts filling the drawing
  let [ox, oy, w, h] = [0, 0, bw, bh];
  if (zoomed[m.name] && box) [ox, oy, w, h] = [box[0][0], box[0][1], Math.max(box[1][0] - box[0][0], 1),
                                              Math.max(box[1][1] - box[0][1], 1)];
  const k = (zoomed[m.name] && box ? 0.95 : 1) * Math.min(c.width / w, c.height / h);
  const X = (x) => (x - ox) * k, Y = (y) => h * k - (y - oy) * k;
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = "#999"; g.strokeRect(X(0), Y(bh), bw * k, bh * k);
  if (box) {  // the sheet's cuts: where the frame goes
    g.strokeStyle = "#1565c0"; g.setLineDash([4, 3]);
    g.strokeRect(X(box[0][0]), Y(box[1][1]), (box[1][0] - box[0][0]) * k, (box[1][1] - box[0][1]) * k);
    g.setLineDash([]);
  }
  for (const [x0, y0, x1, y1, lit, i] of path) {
    if (!lit) continue;
    g.strokeStyle = i < view.done ? "#d50000" : "#bbb";  // run by the controller, not only acknowledged
    g.beginPath(); g.moveTo(X(x0 + wx), Y(y0 + wy)); g.lineTo(X(x1 + wx), Y(y1 + wy)); g.stroke();
  }
  if (wx || wy) {  // the work origin, where the sheet's corner goes
    g.strokeStyle = "#2e7d32";
    g.beginPath(); g.moveTo(X(wx) - 8, Y(wy)); g.lineTo(X(wx) + 8, Y(wy)); g.moveTo(X(wx), Y(wy) - 8);
    g.lineTo(X(wx), Y(wy) + 8); g.stroke();
  }
  g.fillStyle = "#1565c0";
  g.beginPath(); g.arc(X(m.pos[0]), Y(m.pos[1]), 4, 0, 2 * Math.PI); g.fill();
}

function jobRow(j, actions) {
  const tr = el("tr", { id: "job-row-" + j.id },
    el("td", { text: j.id }), el("td", { text: j.name }), el("td", { text: j.laser }),
    el("td", { class: "job-state", text: j.state }));
  if (actions) {
    tr.append(el("td", { text: `${j.acked}/${j.lines}` }), el("td", { class: "resume", text: j.resume_line }));
  }
  tr.append(el("td", { class: "message", text: j.message }));
  const td = el("td");
  const act = (a) => el("button", { class: "job-" + a, text: a, onclick: () => post(`/api/jobs/${j.id}/${a}`)
    .catch((e) => alert(e.message)) });
  if (actions) {
    if (j.state !== "running") td.append(act("up"), act("down"));
    if (j.state === "queued" || j.state === "running") td.append(act("pause"));
    if (j.state === "paused" && j.message.startsWith("waiting for Start")) {
      td.append(el("button", { class: "job-start", text: "start", onclick: () => {
        if (confirm(`start job ${j.id} (${j.name}) on ${j.laser}? The laser will cut.`))
          post(`/api/jobs/${j.id}/resume`).catch((e) => alert(e.message));
      } }));
    } else if (j.state === "paused" || j.state === "interrupted" || j.state === "held") td.append(act("resume"));
    if (j.state !== "cancelled") td.append(act("cancel"));
    if (j.state === "interrupted") td.append(act("retry"));
  } else if (j.state === "failed" || j.state === "cancelled") td.append(act("retry"));
  td.append(el("button", { class: "job-log", text: "log", onclick: () => api(`/api/jobs/${j.id}`).then((d) => {
    document.getElementById("events").textContent = `job ${j.id} ${j.name}\n` + d.events.map(([t, k, m]) =>
      `${new Date(t * 1000).toLocaleTimeString()} ${k} ${m}`).join("\n");
  }) }));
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
  const src = new EventSource("/api/events?token=" + encodeURIComponent(TOKEN));  // no headers on an EventSource
  src.onopen = () => { link.textContent = "live"; link.className = "link live"; };
  src.onmessage = (ev) => render(JSON.parse(ev.data));
  src.onerror = () => { link.textContent = "reconnecting…"; link.className = "link lost"; };
}

document.getElementById("upload").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const form = new FormData();
  form.append("laser", document.getElementById("upload-laser").value);
  if (document.getElementById("upload-start").checked) form.append("start", "1");
  for (const f of document.getElementById("upload-files").files) form.append("files", f);
  const out = document.getElementById("upload-result");
  api("/api/jobs", { method: "POST", body: form })
    .then((r) => {
      out.textContent = "queued: job " + r.added.join(", ") +
        (document.getElementById("upload-start").checked ? "" : " (press start in the queue)");
      out.className = "note";
      document.getElementById("upload-files").value = "";
    })
    .catch((e) => { out.textContent = e.message; out.className = "error"; });
});

listen();
