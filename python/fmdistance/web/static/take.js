// Take page: 3-D playback, energy against time with a cursor and the spikes, the nearest takes side by side.
// URL parameters: ?t=SECONDS seeks; ?from=S&to=E marks a window (a window hit of a subsequence search)
// and loops playback inside it.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("take");
  const id = decodeURIComponent(location.pathname.split("/").pop());
  const main = document.getElementById("main");
  const title = el("h1", {}, "Take");
  main.append(title);
  // the joint positions are asked for at once: playback is what the page is for
  const posesReq = FMD.api(`/api/takes/${encodeURIComponent(id)}/poses`);
  posesReq.catch(() => null);
  let take, info;
  try {
    [take, info] = await Promise.all([FMD.api(`/api/takes/${encodeURIComponent(id)}`), FMD.library()]);
  } catch (e) { FMD.showError(main, e); return; }
  document.title = `${take.name} - ${document.title}`;
  title.replaceChildren(take.name);
  if (take.label) title.append(el("span", { class: "chip", style: "margin-left:.6em;font-size:.6em" }, take.label));

  const details = el("dl", { class: "kv", id: "details" });
  const addKV = (k, v) => { if (v !== null && v !== undefined && v !== "") details.append(el("dt", {}, k), el("dd", {}, v)); };
  addKV("label", take.label || "(unlabelled)");
  for (const [k, v] of Object.entries(take.metadata || {})) addKV(k, FMD.fmt(v));
  addKV("format", take.format);
  addKV("status", take.status);
  addKV("duration", FMD.seconds(take.duration));
  addKV("frames", take.n_frames);
  addKV("frame rate", take.fps ? `${FMD.fmt(take.fps)} fps (${take.fps_source})` : null);
  addKV("skeleton", take.skeleton_info ? `${take.skeleton_info.signature}: ${take.skeleton_info.n_joints} joints, ${take.skeleton_info.n_channels} channels` : take.skeleton);
  addKV("file", take.path);
  if (take.skip_frames) addKV("left out", `${take.skip_frames} leading frame(s) (bind pose)`);
  if (take.warnings && take.warnings.length) addKV("notes", take.warnings.join("; "));
  if (take.top_channels.length) addKV("most energetic", take.top_channels.slice(0, 5).map((c) => c.channel).join(", "));

  if (take.status !== "ok") {
    main.append(el("div", { class: "error", role: "alert" }, `${take.error_kind || "error"}: ${take.error}`), el("div", { class: "card" }, details));
    document.body.dataset.ready = "1";
    return;
  }

  // ---------------------------------------------------------------- layout
  const playerBox = el("div", { class: "player main-player", id: "player" }, el("p", { class: "spinner", style: "padding:1em" }, "Computing the skeleton's motion..."));
  const playBtn = el("button", { class: "primary", id: "play", disabled: true }, "Play");
  const scrub = el("input", { type: "range", id: "scrub", min: 0, max: 1000, value: 0, step: 1, disabled: true, "aria-label": "time" });
  const time = el("span", { class: "time", id: "time" });
  const speed = el("select", { id: "speed" }, [0.1, 0.25, 0.5, 1, 2, 4].map((s) => el("option", { value: s, selected: s === 1 }, `${s}x`)));
  const follow = el("input", { type: "checkbox", id: "follow", checked: true });
  const loopWin = el("input", { type: "checkbox", id: "loopwin", checked: true });
  const win = FMD.param("from") !== null && FMD.param("to") !== null ? [Number(FMD.param("from")), Number(FMD.param("to"))] : null;
  const transport = el("div", { class: "transport" }, playBtn, scrub, time, el("label", {}, "speed ", speed),
    el("label", { title: "keep the body in the middle of the view" }, follow, " follow"),
    win ? el("label", {}, loopWin, ` loop ${win[0].toFixed(2)}-${win[1].toFixed(2)} s`) : null);
  const energyBox = el("div", { class: "energy", id: "energy" }, el("p", { class: "spinner" }, "Computing the energy..."));
  const logY = el("input", { type: "checkbox", id: "logy" });
  const spikesBox = el("div", { id: "spikes", class: "muted" });
  const beside = el("div", { class: "beside", id: "beside" });
  const fsSel = FMD.featureSelect(info, FMD.param("feature_set", info.default_feature_set), "fs");
  const kIn = el("input", { type: "number", id: "k", min: 1, max: 50, value: FMD.param("k", "5"), style: "width:4em" });
  const nbBox = el("div", { id: "neighbours" });
  const allBtn = el("button", { id: "allbeside", disabled: true }, "Play all beside");
  main.append(el("div", { class: "stage" },
    el("div", {},
      playerBox, transport,
      el("div", { class: "card" }, el("div", { class: "controls", style: "margin:0" }, el("b", {}, "Energy against time"), el("span", { class: "muted" }, "(sum and most energetic channels; red: spikes; click to jump there)"), el("label", {}, logY, " log scale")), energyBox, spikesBox),
      el("h2", {}, "Side by side"), el("p", { class: "muted", id: "beside-hint" }, "Nearest takes you play beside this one follow the same clock (shorter takes loop)."), beside),
    el("div", {},
      el("div", { class: "card" }, details, el("p", {}, el("a", { href: `/map?highlight=${encodeURIComponent(id)}` }, "Show on the map"))),
      el("div", { class: "card" }, el("b", {}, "Nearest takes"),
        el("div", { class: "controls", style: "margin:.4em 0" }, el("label", {}, "k ", kIn), fsSel), allBtn, nbBox))));

  // ---------------------------------------------------------------- playback
  const clock = new Player.Clock();
  clock.window = win;
  let mainView = null;
  function setTimeText(t) {
    const f = mainView ? mainView.frameAt(t) + 1 : 0;
    time.textContent = `${t.toFixed(2)} / ${clock.duration.toFixed(2)} s, frame ${f}`;
  }
  clock.onTime((t) => {
    if (!scrub.matches(":active")) scrub.value = clock.duration > 0 ? Math.round((1000 * t) / clock.duration) : 0;
    setTimeText(t);
    playBtn.textContent = clock.playing ? "Pause" : "Play";
    moveCursor(t);
  });
  playBtn.addEventListener("click", () => clock.toggle());
  scrub.addEventListener("input", () => { clock.seek((Number(scrub.value) / 1000) * clock.duration); });
  speed.addEventListener("change", () => { clock.speed = Number(speed.value); });
  follow.addEventListener("change", () => { for (const v of clock.views) v.follow = follow.checked; clock.seek(clock.t); });
  loopWin.addEventListener("change", () => { clock.loopWindow = loopWin.checked; });
  clock.loopWindow = !!win;
  document.addEventListener("keydown", (e) => {
    if (e.target.matches("input[type=text], input[type=number], input[type=search], select")) return;
    if (e.code === "Space") { e.preventDefault(); clock.toggle(); }
    if (e.code === "ArrowRight") clock.seek(clock.t + 1 / (mainView ? mainView.poses.fps : 30));
    if (e.code === "ArrowLeft") clock.seek(clock.t - 1 / (mainView ? mainView.poses.fps : 30));
  });

  let startPlotly;
  const playerShown = new Promise((resolve) => { startPlotly = resolve; });
  posesReq.then((d) => {
    const poses = FMD.decodePoses(d);
    mainView = new Player.View(playerBox, poses, { name: take.name });
    clock.duration = poses.duration;
    clock.add(mainView);
    playBtn.disabled = false; scrub.disabled = false;
    const t0 = win ? win[0] : Number(FMD.param("t", "0"));
    clock.seek(Number.isFinite(t0) ? t0 : 0);
    document.body.dataset.player = "1";
    performance.mark("fmd-first-frame"); // read by bench/bench_web.py
    setTimeout(startPlotly, 0);
  }).catch((e) => { FMD.showError(playerBox, e); startPlotly(); });

  // ---------------------------------------------------------------- energy
  let energyPlot = null, cursor = null;
  function moveCursor(t) {
    if (!energyPlot || !cursor || !energyPlot._fullLayout || !energyPlot._fullLayout.xaxis) return;
    const xa = energyPlot._fullLayout.xaxis;
    const x = xa.l2p(t) + energyPlot._fullLayout._size.l;
    cursor.style.left = `${x}px`;
    cursor.style.top = `${energyPlot._fullLayout._size.t}px`;
    cursor.style.height = `${energyPlot._fullLayout._size.h}px`;
    cursor.style.display = x >= energyPlot._fullLayout._size.l && x <= energyPlot._fullLayout._size.l + energyPlot._fullLayout._size.w ? "block" : "none";
  }
  function drawEnergy(e) {
    const fps = e.fps;
    const tt = e.frames.map((f) => (f - 1) / fps);
    const traces = [{ x: tt, y: e.total, name: "all channels", mode: "lines", line: { color: "#1d2330", width: 2 }, hovertemplate: "%{x:.2f} s: %{y:.4g}<extra>all</extra>" }];
    for (const c of e.channels) traces.push({ x: tt, y: c.values, name: FMD.escapeHtml(c.name), mode: "lines", line: { width: 1 }, hovertemplate: `%{x:.2f} s: %{y:.4g}<extra>${FMD.escapeHtml(c.name)}</extra>` });
    const shapes = [], annotations = [];
    if (e.skipped_frames > 0) shapes.push({ type: "rect", xref: "x", yref: "paper", x0: 0, x1: e.skipped_frames / fps, y0: 0, y1: 1, fillcolor: "#9aa3b5", opacity: 0.18, line: { width: 0 } });
    if (win) shapes.push({ type: "rect", xref: "x", yref: "paper", x0: win[0], x1: win[1], y0: 0, y1: 1, fillcolor: "#f2c200", opacity: 0.2, line: { width: 0 } });
    for (const s of e.spikes) {
      shapes.push({ type: "rect", xref: "x", yref: "paper", x0: (s.first - 1) / fps, x1: (s.last - 1) / fps + 1 / fps, y0: 0, y1: 1, fillcolor: "#c62f2f", opacity: 0.25, line: { color: "#c62f2f", width: 1 } });
      annotations.push({ x: (s.frame - 1) / fps, y: 1, xref: "x", yref: "paper", text: `frame ${s.frame}`, showarrow: false, font: { color: "#c62f2f", size: 11 }, yanchor: "bottom" });
    }
    const layout = {
      margin: { l: 60, r: 10, t: 18, b: 36 }, height: 260, showlegend: true, legend: { orientation: "h", y: -0.25, font: { size: 10 } },
      xaxis: { title: { text: "time (s)", standoff: 4 }, range: [0, Math.max(...tt, 0)] }, yaxis: { title: { text: e.unit }, type: logY.checked ? "log" : "linear" },
      shapes, annotations,
    };
    energyBox.replaceChildren();
    const plot = el("div", { id: "energy-plot" });
    cursor = el("div", { class: "cursor", id: "cursor" });
    energyBox.append(plot, cursor);
    playerShown.then(FMD.plotly).then((Plotly) => Plotly.newPlot(plot, traces, layout, { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["select2d", "lasso2d"] }).then((gd) => {
      energyPlot = gd;
      moveCursor(clock.t);
      gd.on("plotly_click", (ev) => { if (ev.points && ev.points.length) clock.seek(ev.points[0].x); });
      gd.on("plotly_relayout", () => moveCursor(clock.t));
      document.body.dataset.energy = "1";
    })).catch((err) => FMD.showError(energyBox, err));
    spikesBox.replaceChildren(e.spikes.length
      ? el("div", {}, `${e.spikes.length} spike(s) (robust z > ${e.threshold}): `, ...e.spikes.map((s, i) => [i ? ", " : "",
        el("a", { href: "#", class: "spike", onclick: (ev) => { ev.preventDefault(); clock.pause(); clock.seek((s.frame - 1) / fps); } }, `frame ${s.frame}`),
        ` (${s.channels.split(",").slice(0, 2).join(", ")})`]))
      : `No energy spikes (robust z > ${e.threshold}).`);
  }
  let energyData = null;
  FMD.api(`/api/takes/${encodeURIComponent(id)}/energy`).then((e) => { energyData = e; drawEnergy(e); })
    .catch((e) => FMD.showError(energyBox, e));
  logY.addEventListener("change", () => { if (energyData) drawEnergy(energyData); });

  // ---------------------------------------------------------------- neighbours
  const besideViews = new Map();
  async function playBeside(hit) {
    if (besideViews.has(hit.id)) return besideViews.get(hit.id);
    const box = el("div", { class: "player", dataset: { id: hit.id } }, el("p", { class: "spinner", style: "padding:1em" }, "Loading..."));
    const remove = el("button", { style: "position:absolute;right:.3em;top:.3em;z-index:2", title: "remove", onclick: () => { clock.remove(besideViews.get(hit.id)); besideViews.delete(hit.id); card.remove(); } }, "\u00d7");
    const card = el("div", { style: "position:relative" }, box, remove,
      el("div", { class: "muted", style: "font-size:.85em" }, `#${hit.rank} `, FMD.takeLink(hit.id, hit.name), hit.label ? ` (${hit.label})` : "", `, distance ${FMD.fmt(hit.distance)}`));
    beside.append(card);
    besideViews.set(hit.id, null);
    try {
      const poses = FMD.decodePoses(await FMD.api(`/api/takes/${encodeURIComponent(hit.id)}/poses`));
      const v = new Player.View(box, poses, { name: hit.name, follow: follow.checked });
      besideViews.set(hit.id, v);
      clock.add(v);
      document.body.dataset.beside = String(clock.views.length - 1);
      return v;
    } catch (e) { FMD.showError(box, e); return null; }
  }
  let nbRequest = 0; // only the latest request's answer is shown (an older, slower one may come back later)
  async function loadNeighbours() {
    const mine = ++nbRequest;
    nbBox.replaceChildren(el("p", { class: "spinner" }, "Searching..."));
    allBtn.disabled = true;
    try {
      const r = await FMD.api(`/api/takes/${encodeURIComponent(id)}/neighbours` + FMD.qs({ k: kIn.value, feature_set: fsSel.value !== info.default_feature_set ? fsSel.value : "" }));
      if (mine !== nbRequest) return;
      const rows = r.hits.map((h) => el("tr", { dataset: { id: h.id } },
        el("td", { class: "num" }, h.rank), el("td", {}, FMD.takeLink(h.id, h.name)), el("td", {}, h.label || ""),
        el("td", { class: "num" }, FMD.fmt(h.distance)),
        el("td", {}, el("button", { class: "beside-btn", onclick: () => playBeside(h) }, "beside"))));
      nbBox.replaceChildren(
        r.note ? el("div", { class: "note" }, r.note) : "",
        el("table", { class: "data", id: "nbtable" }, el("thead", {}, el("tr", {}, ["#", "take", "label", "distance", ""].map((h) => el("th", {}, h)))), el("tbody", {}, rows)));
      allBtn.disabled = r.hits.length === 0;
      allBtn.onclick = () => Promise.all(r.hits.map(playBeside));
      document.body.dataset.neighbours = String(r.hits.length);
    } catch (e) { if (mine === nbRequest) FMD.showError(nbBox, e); }
  }
  fsSel.addEventListener("change", loadNeighbours);
  kIn.addEventListener("change", loadNeighbours);
  loadNeighbours();
  document.body.dataset.ready = "1";
})();
