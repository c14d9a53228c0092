// Map page: the 3-D map of a feature set (plotly), coloured by label or a metadata column, outliers
// marked; a click on a point opens its take. ?feature_set=&pca=&colour=&outliers=&highlight=ID
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("map");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Map"));
  let info, takes;
  try {
    [info, takes] = await Promise.all([FMD.library(), FMD.api("/api/takes?status=ok")]);
  } catch (e) { FMD.showError(main, e); return; }
  const byId = new Map(takes.takes.map((t) => [t.id, t]));
  const fileOf = (p) => (byId.get(p.id) || {}).path || p.name; // names repeat across sources: say the file
  // on the plot, the shortest end of each path that no other entry shares (bvh/05/05_05.bvh)
  const shortOf = (() => {
    const parts = new Map(takes.takes.map((t) => [t.id, String(t.path || t.name).split(/[\\/]/)]));
    const short = new Map();
    const depth = Math.max(1, ...[...parts.values()].map((q) => q.length));
    for (let k = 1; k <= depth && short.size < parts.size; k++) {
      const count = new Map();
      for (const q of parts.values()) { const s = q.slice(-k).join("/"); count.set(s, (count.get(s) || 0) + 1); }
      for (const [id, q] of parts) { const s = q.slice(-k).join("/"); if (!short.has(id) && (count.get(s) === 1 || k >= q.length)) short.set(id, s); }
    }
    return (p) => short.get(p.id) || fileOf(p);
  })();
  const fs = FMD.featureSelect(info, FMD.param("feature_set", info.map_feature_set), "fs");
  const pca = el("select", { id: "pca" }, [["", "when not 3-D"], ["true", "always"], ["false", "never"]].map(([v, t]) => el("option", { value: v, selected: v === FMD.param("pca", "") }, t)));
  const colour = el("select", { id: "colour" }, info.colour_columns.map((c) => el("option", { value: c, selected: c === FMD.param("colour", "label") }, c)));
  const nOut = el("input", { type: "number", id: "nout", min: 0, max: 200, value: FMD.param("outliers", "10"), style: "width:4.5em" });
  const skelSel = info.skeletons.length > 1 ? el("select", { id: "skel" }, el("option", { value: "" }, "all (body-part sets)"),
    info.skeletons.map((g) => el("option", { value: g.skeleton, selected: g.skeleton === FMD.param("skeleton") }, `${g.skeleton.slice(0, 8)}: ${g.entries} takes, e.g. ${g.example}`))) : null;
  const copies = el("input", { type: "checkbox", id: "copies", checked: !!FMD.param("copies") });
  const highlight = FMD.param("highlight");
  const plot = el("div", { id: "map" });
  const status = el("div", { id: "mapstatus" });
  const outList = el("div", { id: "outlist", class: "muted" });
  main.append(
    el("div", { class: "controls" }, el("label", {}, "Feature set ", fs), el("label", {}, "Principal components ", pca),
      el("label", {}, "Colour by ", colour), el("label", {}, "Outliers marked ", nOut), el("label", {}, copies, " mark copies"), skelSel ? el("label", {}, "Skeleton ", skelSel) : null),
    el("p", { class: "legend-note" }, "Drag to turn, scroll to zoom; click a point to open its take. Red diamonds: the most unusual takes (see Outliers)."),
    status, plot, outList);

  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
    "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d", "#31a354", "#756bb1", "#636363"];
  const valueOf = (t, c) => (t ? (c in t ? t[c] : (t.metadata || {})[c]) : null);

  async function draw() {
    status.replaceChildren(el("p", { class: "spinner" }, "Computing the map..."));
    const skeleton = skelSel ? skelSel.value : "";
    const u = FMD.qs({ feature_set: fs.value, pca: pca.value, outliers: nOut.value, skeleton, copies: copies.checked ? "true" : "" });
    history.replaceState(null, "", location.pathname + FMD.qs({ feature_set: fs.value, pca: pca.value, colour: colour.value, outliers: nOut.value, skeleton, highlight, copies: copies.checked ? "1" : "" }));
    let m;
    try { m = await FMD.api("/api/map" + u); } catch (e) { FMD.showError(status, e); Plotly.purge(plot); return; }
    status.replaceChildren(el("div", { class: "muted" }, `${m.points.length} takes under ${m.feature_set}` + (m.pca ? " (first three principal components)" : "") + `; outliers by ${m.outlier_feature_set}.`),
      ...(m.notes || []).map((t) => el("p", { class: "note" }, "note: " + t)));
    const c = colour.value;
    const pts = m.points.map((p) => ({ ...p, v: valueOf(byId.get(p.id), c) }));
    const numeric = pts.length > 0 && pts.every((p) => p.v === null || typeof p.v === "number") && pts.some((p) => typeof p.v === "number") && c !== "label";
    const hover = (p) => `<b>${FMD.escapeHtml(fileOf(p))}</b><br>${FMD.escapeHtml(c)}: ${FMD.escapeHtml(p.v ?? "(none)")}`;
    const base = (list) => ({ type: "scatter3d", mode: "markers", x: list.map((p) => p.x), y: list.map((p) => p.y), z: list.map((p) => p.z),
      customdata: list.map((p) => p.id), text: list.map(hover), hovertemplate: "%{text}<extra></extra>" });
    const traces = [];
    if (numeric) {
      traces.push({ ...base(pts), name: c, marker: { size: 4, color: pts.map((p) => p.v), colorscale: "Viridis", colorbar: { title: { text: FMD.escapeHtml(c) } }, line: { width: 0 } } });
    } else {
      const groups = new Map();
      for (const p of pts) { const k = p.v === null || p.v === undefined || p.v === "" ? "(none)" : String(p.v); if (!groups.has(k)) groups.set(k, []); groups.get(k).push(p); }
      const keys = [...groups.keys()].sort((a, b) => (a === "(none)") - (b === "(none)") || a.localeCompare(b, undefined, { numeric: true }));
      keys.forEach((k, i) => traces.push({ ...base(groups.get(k)), name: FMD.escapeHtml(k), marker: { size: 4, color: k === "(none)" ? "#b0b6c2" : PALETTE[i % PALETTE.length], line: { width: 0 } } }));
    }
    const outs = pts.filter((p) => p.outlier);
    if (outs.length) traces.push({ ...base(outs), name: "outlier", mode: "markers+text", text: outs.map((p) => FMD.escapeHtml(shortOf(p))), hovertext: outs.map(hover), hovertemplate: "%{hovertext}<extra>outlier</extra>",
      textposition: "top center", textfont: { color: "#c62f2f", size: 10 }, marker: { size: 7, symbol: "diamond-open", color: "#c62f2f", line: { width: 2 } } });
    const dup = pts.filter((p) => p.copy_group !== null && p.copy_group !== undefined);
    if (dup.length) traces.push({ ...base(dup), name: "copy", mode: "markers", hovertext: dup.map((p) => hover(p) + `<br>copies: group ${p.copy_group}`), hovertemplate: "%{hovertext}<extra>copy</extra>",
      marker: { size: 8, symbol: "circle-open", color: "#111", line: { width: 2 } } });
    document.body.dataset.copies = String(dup.length);
    const hl = pts.find((p) => p.id === highlight);
    if (hl) traces.push({ ...base([hl]), name: "this take", mode: "markers+text", text: [FMD.escapeHtml(hl.name)], hovertext: [hover(hl)], hovertemplate: "%{hovertext}<extra></extra>", textposition: "top center", marker: { size: 11, color: "#f2c200", line: { color: "#1d2330", width: 2 } } });
    const [ax, ay, az] = m.axes.map(FMD.escapeHtml);
    const layout = { margin: { l: 0, r: 0, t: 10, b: 0 }, height: 640, legend: { title: { text: FMD.escapeHtml(c) } },
      scene: { xaxis: { title: { text: ax } }, yaxis: { title: { text: ay } }, zaxis: { title: { text: az } } } };
    const gd = await Plotly.react(plot, traces, layout, { displaylogo: false, responsive: true });
    gd.removeAllListeners && gd.removeAllListeners("plotly_click");
    gd.on("plotly_click", (ev) => { const p = ev.points && ev.points[0]; if (p && p.customdata) location.href = `/take/${encodeURIComponent(p.customdata)}`; });
    outList.replaceChildren(outs.length ? el("p", {}, "Outliers marked: ", ...outs.map((p, i) => [i ? ", " : "", FMD.takeLink(p.id, shortOf(p))]), " (", el("a", { href: "/outliers" }, "all scores"), ")") : "");
    document.body.dataset.ready = "1";
    document.body.dataset.points = String(pts.length);
  }
  for (const x of [fs, pca, colour, nOut, copies, skelSel].filter(Boolean)) x.addEventListener("change", draw);
  draw();
})();
