// Search page: drop a BVH or AMC file (with its ASF) or pick a library entry, and get its neighbours.
// Hits of a window search (subsequence search) carry start_s/end_s: their links open the take at that
// window (/take/ID?from=S&to=E), which the Take page marks and loops.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("search");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Search"));
  let info, takes;
  try {
    [info, takes] = await Promise.all([FMD.library(), FMD.api("/api/takes?status=ok")]);
  } catch (e) { FMD.showError(main, e); return; }

  const fileIn = el("input", { type: "file", id: "file", accept: ".bvh,.amc,.asf", multiple: true, style: "display:none" });
  const drop = el("div", { class: "dropzone", id: "drop", tabindex: 0, role: "button" },
    el("b", {}, "Drop a .bvh or .amc file here"), el("br"), "(with its .asf for an AMC; without one the standard CMU skeleton is used) or click to choose",
    el("br"), el("span", { class: "muted" }, `at most ${(info.max_upload_bytes / 2 ** 20).toFixed(0)} MiB; the file is only read, never added to the library`));
  const names = el("datalist", { id: "names" }, takes.takes.map((t) => el("option", { value: t.name }, t.label || "")));
  const entry = el("input", { type: "text", id: "entry", list: "names", placeholder: "a take's name", size: 22 });
  const go = el("button", { id: "go" }, "Find neighbours");
  const fs = FMD.featureSelect(info, FMD.param("feature_set", info.default_feature_set), "fs");
  const k = el("input", { type: "number", id: "k", min: 1, max: 200, value: 10, style: "width:4.5em" });
  const fps = el("input", { type: "number", id: "fps", min: 1, step: "any", placeholder: "120", style: "width:5.5em", title: "AMC files carry no frame rate" });
  const out = el("div", { id: "results" });
  main.append(
    el("div", { class: "controls" }, el("label", {}, "k ", k), el("label", {}, "Feature set ", fs), el("label", {}, "AMC frame rate ", fps)),
    el("div", { class: "stage", style: "grid-template-columns: 1fr 1fr" },
      el("div", { class: "card" }, el("b", {}, "By file"), drop, fileIn),
      el("div", { class: "card" }, el("b", {}, "By library entry"), el("p", {}, entry, " ", go, names),
        el("p", { class: "muted" }, "Or open a take and look at its nearest takes beside it."))),
    out);

  const clock = new Player.Clock();
  let lastQuery = null;
  let request = 0; // only the latest search is shown (an older, slower answer may come back later)

  function render(r, queryPoses) {
    clock.views = [];
    clock.pause();
    const q = r.query;
    const qBox = el("div", { class: "player", style: "height:300px", id: "qplayer" });
    const playBtn = el("button", { class: "primary", id: "play", onclick: () => clock.toggle() }, "Play");
    clock.onTime(() => { playBtn.textContent = clock.playing ? "Pause" : "Play"; });
    const beside = el("div", { class: "beside", id: "beside" });
    const rows = r.hits.map((h) => {
      const win = h.start_s !== null && h.start_s !== undefined ? `?from=${h.start_s}&to=${h.end_s}` : "";
      return el("tr", { dataset: { id: h.id } },
        el("td", { class: "num" }, h.rank), el("td", {}, FMD.takeLink(h.id, h.name, win)), el("td", {}, h.label || ""),
        el("td", { class: "num" }, FMD.fmt(h.distance)),
        el("td", {}, win ? `${FMD.seconds(h.start_s)} - ${FMD.seconds(h.end_s)}` : "whole take"),
        el("td", {}, el("button", { class: "beside-btn", onclick: async (ev) => {
          ev.target.disabled = true;
          const box = el("div", { class: "player" });
          beside.append(el("div", {}, box, el("div", { class: "muted", style: "font-size:.85em" }, `#${h.rank} ${h.name}, distance ${FMD.fmt(h.distance)}`)));
          try {
            const v = new Player.View(box, FMD.decodePoses(await FMD.api(`/api/takes/${encodeURIComponent(h.id)}/poses`)), { name: h.name });
            clock.add(v);
            if (!clock.duration) clock.duration = v.poses.duration;
          } catch (e) { FMD.showError(box, e); }
        } }, "play beside")));
    });
    const facts = [q.format, q.n_frames ? `${q.n_frames} frames` : null, q.fps ? `${FMD.fmt(q.fps)} fps (${q.fps_source})` : null, q.duration ? FMD.seconds(q.duration) : null].filter(Boolean).join(", ");
    out.replaceChildren(
      el("h2", {}, `${r.hits.length} nearest of `, q.kind === "entry" ? FMD.takeLink(q.id, q.name) : q.name, ` under ${r.feature_set}`),
      r.note ? el("div", { class: "note" }, r.note) : "",
      (q.warnings || []).length ? el("div", { class: "note" }, "Notes on the file: " + q.warnings.join("; ")) : "",
      el("div", { class: "stage" },
        el("div", {}, el("table", { class: "data", id: "hits" },
          el("thead", {}, el("tr", {}, ["#", "take", "label", "distance", "where", ""].map((t) => el("th", {}, t)))), el("tbody", {}, rows))),
        el("div", {}, qBox, el("div", { class: "transport" }, playBtn, el("span", { class: "muted" }, facts)))),
      el("h2", {}, "Side by side"), beside);
    if (queryPoses) {
      const v = new Player.View(qBox, FMD.decodePoses(queryPoses), { name: q.name });
      clock.duration = v.poses.duration;
      clock.add(v);
    } else qBox.replaceChildren(el("p", { class: "muted", style: "padding:1em" }, "(no playback for this query)"));
    document.body.dataset.hits = String(r.hits.length);
  }

  async function searchFiles(files) {
    files = [...files];
    if (!files.length) return;
    const big = files.find((f) => f.size > info.max_upload_bytes);
    if (big) { FMD.showError(out, new Error(`${big.name} is larger than this server takes (${(info.max_upload_bytes / 2 ** 20).toFixed(0)} MiB)`)); return; }
    const motion = files.filter((f) => !f.name.toLowerCase().endsWith(".asf"));
    const asf = files.filter((f) => f.name.toLowerCase().endsWith(".asf"));
    if (motion.length !== 1) { FMD.showError(out, new Error(`Drop one .bvh or .amc file (and, for an AMC, its .asf); got ${motion.length} motion file(s).`)); return; }
    const form = new FormData();
    form.append("file", motion[0], motion[0].name);
    if (asf.length) form.append("asf", asf[0], asf[0].name);
    form.append("k", k.value);
    if (fs.value !== info.default_feature_set) form.append("feature_set", fs.value); // else the server picks, and may fall back
    if (fps.value) form.append("fps", fps.value);
    const mine = ++request;
    out.replaceChildren(el("p", { class: "spinner" }, `Reading ${motion[0].name} and searching...`));
    delete document.body.dataset.hits;
    try {
      const r = await FMD.api("/api/search", { method: "POST", body: form });
      lastQuery = () => searchFiles(files);
      const poses = await FMD.api(`/api/uploads/${r.query.id}/poses`).catch(() => null);
      if (mine !== request) return;
      render(r, poses);
    } catch (e) { if (mine === request) { FMD.showError(out, e); document.body.dataset.hits = "error"; } }
  }

  async function searchEntry() {
    const name = entry.value.trim();
    const t = takes.takes.find((x) => x.name === name) || takes.takes.find((x) => x.id === name);
    if (!t) { FMD.showError(out, new Error(`No take of the library is named ${JSON.stringify(name)}.`)); return; }
    const mine = ++request;
    out.replaceChildren(el("p", { class: "spinner" }, "Searching..."));
    try {
      const [r, poses] = await Promise.all([
        FMD.api(`/api/takes/${encodeURIComponent(t.id)}/neighbours` + FMD.qs({ k: k.value, feature_set: fs.value !== info.default_feature_set ? fs.value : "" })), // the default may give way (a rig that is not humanoid)
        FMD.api(`/api/takes/${encodeURIComponent(t.id)}/poses`).catch(() => null)]);
      lastQuery = searchEntry;
      if (mine !== request) return;
      render(r, poses);
    } catch (e) { if (mine === request) FMD.showError(out, e); }
  }

  drop.addEventListener("click", () => fileIn.click());
  drop.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") fileIn.click(); });
  fileIn.addEventListener("change", () => searchFiles(fileIn.files));
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => { e.preventDefault(); drop.classList.remove("over"); searchFiles(e.dataTransfer.files); });
  go.addEventListener("click", searchEntry);
  entry.addEventListener("keydown", (e) => { if (e.key === "Enter") searchEntry(); });
  for (const x of [fs, k]) x.addEventListener("change", () => { if (lastQuery) lastQuery(); });
  if (FMD.param("entry")) { entry.value = FMD.param("entry"); searchEntry(); }
  document.body.dataset.ready = "1";
})();
