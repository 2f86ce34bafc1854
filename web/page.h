// The page ustir-web serves at /: plain HTML, CSS and a little JavaScript,
// no framework. It polls /api/jobs once a second for the job list, and the
// selected job's /api/jobs/ID for its samples and fit, and draws S(N) as
// SVG itself.
#pragma once

namespace ustir::web {

inline constexpr const char* kPage = R"html(<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>ustir</title>
<style>
body{font-family:sans-serif;margin:1em 2em;color:#222}
table{border-collapse:collapse}td,th{padding:2px 8px;border-bottom:1px solid #ddd;text-align:right}
td.l,th.l{text-align:left}tr.sel{background:#eef4ff}tr{cursor:pointer}
.bar{display:inline-block;width:120px;height:8px;background:#eee}.bar i{display:block;height:8px;background:#3a7}
#err{color:#b00}fieldset{display:inline-block;margin-right:1em}
</style></head><body>
<h1>ustir: mixing jobs</h1>
<form id="submit"><fieldset><legend>submit a job</legend>
rpm <input name="rpm" value="30" size="4"> revolutions <input name="revs" value="2" size="4">
grains <input name="particles" value="400" size="6">
shape <select name="shape"><option>sphere</option><option>multisphere:3</option>
<option>multisphere:5</option><option>ellipsoid</option></select>
<button>submit</button></fieldset></form><span id="err"></span>
<h2>Jobs</h2>
<table id="jobs"><thead><tr><th>job</th><th class="l">state</th><th>rpm</th><th class="l">progress</th>
<th>N</th><th>S</th><th>lost</th><th class="l">worker</th><th></th></tr></thead><tbody></tbody></table>
<h2 id="title">S(N)</h2>
<svg id="plot" width="640" height="360" viewBox="0 0 640 360"></svg>
<p id="fit"></p>
<h2>The bed along the axis</h2>
<img id="bed-start" alt="" width="400"> <img id="bed-end" alt="" width="400">
<script>
"use strict";
let selected = Number(new URLSearchParams(location.search).get("job")) || 0;
const fmt = (v, d) => (v === undefined || v === null) ? "" : Number(v).toFixed(d);
async function get(url) { const r = await fetch(url); if (!r.ok) throw new Error(await r.text()); return r.json(); }
function row(j) {
  const s = j.last_sample || {}, done = j.samples_done || 0, total = j.total_samples || 0;
  const tr = document.createElement("tr");
  tr.id = "job-" + j.id;
  if (Number(j.id) === selected) tr.className = "sel";
  const pct = total ? Math.round(100 * done / total) : 0;
  tr.innerHTML = `<td>${j.id}</td><td class="l">${j.state.replace("JOB_STATE_", "").toLowerCase()}</td>` +
    `<td>${fmt(j.rpm, 0)}</td><td class="l"><span class="bar"><i style="width:${pct}%"></i></span> ${done}/${total}</td>` +
    `<td>${fmt(s.revolution, 2)}</td><td>${fmt(s.separation_index, 4)}</td><td>${s.particles_lost || 0}</td>` +
    `<td class="l worker">${j.worker || ""}</td>` +
    `<td>${/QUEUED|RUNNING/.test(j.state) ? '<button class="cancel">cancel</button>' : ""}</td>`;
  tr.onclick = () => { selected = Number(j.id); history.replaceState(null, "", "?job=" + j.id); refresh(); };
  const c = tr.querySelector(".cancel");
  if (c) c.onclick = async (e) => { e.stopPropagation(); await fetch(`/api/jobs/${j.id}/cancel`, {method: "POST"}); refresh(); };
  return tr;
}
function plot(detail) {
  const svg = document.getElementById("plot"), W = 640, H = 360, L = 50, R = 20, T = 15, B = 40;
  const pts = (detail.samples.samples || []).map(s => [s.revolution || 0, s.separation_index || 0]);
  const nmax = Math.max(1, ...pts.map(p => p[0])), smax = Math.max(0.5, ...pts.map(p => p[1]));
  const x = n => L + (W - L - R) * n / nmax, y = s => H - B - (H - T - B) * s / (1.1 * smax);
  let out = `<line x1="${L}" y1="${H - B}" x2="${W - R}" y2="${H - B}" stroke="#444"/>` +
            `<line x1="${L}" y1="${T}" x2="${L}" y2="${H - B}" stroke="#444"/>` +
            `<text x="${W / 2}" y="${H - 8}" text-anchor="middle" font-size="12">shaft revolutions N</text>` +
            `<text x="12" y="${H / 2}" font-size="12" transform="rotate(-90 12 ${H / 2})" text-anchor="middle">separation index S</text>` +
            `<text x="${L - 6}" y="${y(0) + 4}" text-anchor="end" font-size="11">0</text>` +
            `<text x="${L - 6}" y="${y(smax) + 4}" text-anchor="end" font-size="11">${fmt(smax, 2)}</text>` +
            `<text x="${x(nmax)}" y="${H - B + 14}" text-anchor="middle" font-size="11">${fmt(nmax, 1)}</text>`;
  const f = detail.fit;
  if (f) {
    let d = "";
    for (let i = 0; i <= 100; i++) { const n = nmax * i / 100; d += (i ? "L" : "M") + x(n).toFixed(1) + " " + y((f.s0 || 0) + (f.a || 0) * Math.exp(-(f.b || 0) * n)).toFixed(1); }
    out += `<path class="fit" d="${d}" fill="none" stroke="#d62" stroke-width="1.5"/>`;
  }
  for (const [n, s] of pts) out += `<circle class="sample" cx="${x(n).toFixed(1)}" cy="${y(s).toFixed(1)}" r="3.5" fill="#27a"/>`;
  svg.innerHTML = out;
  const shown = (img, at, when) => {
    const src = `/api/jobs/${detail.job.id}/bed.svg?at=${at}&n=${when}`;
    if (img.getAttribute("src") !== src) img.setAttribute("src", src);
  };
  if (pts.length) shown(document.getElementById("bed-start"), "start", 0);
  if (/DONE|FAILED|CANCELLED/.test(detail.job.state)) shown(document.getElementById("bed-end"), "end", pts.length);
  document.getElementById("title").textContent = `S(N) of job ${detail.job.id} (${fmt(detail.job.rpm, 0)} rpm, ${pts.length} samples)`;
  document.getElementById("fit").textContent = f ?
    `eq. (10) S = s0 + a exp(-b N): s0 = ${fmt(f.s0, 4)}, a = ${fmt(f.a, 4)}, b = ${fmt(f.b, 4)}, R² = ${fmt(f.r_squared, 4)}` :
    "eq. (10) not fitted yet (too few samples)";
}
async function refresh() {
  try {
    const jobs = await get("/api/jobs");
    const body = document.querySelector("#jobs tbody");
    body.replaceChildren(...jobs.map(row));
    if (!selected && jobs.length) selected = Number(jobs[jobs.length - 1].id);
    if (selected) plot(await get("/api/jobs/" + selected));
    document.getElementById("err").textContent = "";
  } catch (e) { document.getElementById("err").textContent = String(e.message || e); }
}
document.getElementById("submit").onsubmit = async (e) => {
  e.preventDefault();
  const r = await fetch("/api/jobs", {method: "POST", body: new URLSearchParams(new FormData(e.target))});
  const text = await r.text();
  if (!r.ok) { document.getElementById("err").textContent = text; return; }
  selected = Number(JSON.parse(text).id); refresh();
};
refresh();
setInterval(refresh, 1000);
</script></body></html>
)html";

}  // namespace ustir::web
