// Outliers page: every take's outlier scores (neighbour distance, total energy, glitches), most unusual first,
// as `fmdistance outliers` gives them (the same default feature set and columns); takes named by source file.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("outliers");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Outliers"));
  let info;
  try { info = await FMD.library(); } catch (e) { FMD.showError(main, e); return; }
  const fs = FMD.featureSelect(info, FMD.param("feature_set", info.default_feature_set), "fs");
  const k = el("input", { type: "number", id: "k", min: 1, max: 100, value: FMD.param("k", "5"), style: "width:4em" });
  const n = el("input", { type: "number", id: "n", min: 1, max: 100000, value: FMD.param("n", "25"), style: "width:5em" });
  const skelSel = info.skeletons.length > 1 ? el("select", { id: "skel" }, el("option", { value: "" }, "all (body-part sets)"),
    info.skeletons.map((g) => el("option", { value: g.skeleton, selected: g.skeleton === FMD.param("skeleton") }, `${g.skeleton.slice(0, 8)}: ${g.entries} takes, e.g. ${g.example}`))) : null;
  const out = el("div", { id: "outliers" });
  main.append(
    el("p", { class: "muted" }, "A take is unusual when it is far from its k-th nearest take (distance), carries far more energy than the rest (noisy captures) ",
      "or has glitches (frames whose pose jumps away and back: capture errors): score = the largest of the distance z, the energy z and the glitch score. ", el("a", { href: "/map" }, "See them on the map"), ", or in the ", el("a", { href: "/report" }, "report"), "."),
    el("div", { class: "controls" }, el("label", {}, "Feature set ", fs), el("label", {}, "k ", k), el("label", {}, "show ", n), skelSel ? el("label", {}, "Skeleton ", skelSel) : null), out);
  async function load() {
    out.replaceChildren(el("p", { class: "spinner" }, "Scoring..."));
    const skeleton = skelSel ? skelSel.value : "";
    history.replaceState(null, "", location.pathname + FMD.qs({ feature_set: fs.value, k: k.value, n: n.value, skeleton }));
    try {
      const url = "/api/outliers" + FMD.qs({ feature_set: fs.value, k: k.value, n: n.value, skeleton });
      const resp = await fetch(url);
      const rows = resp.ok ? await resp.json() : await FMD.api(url); // FMD.api throws the server's message
      let notes = [];
      try { notes = JSON.parse(resp.headers.get("X-Fmdistance-Notes") || "[]"); } catch (_) { notes = []; }
      const used = resp.headers.get("X-Fmdistance-Feature-Set") || fs.value;
      const files = relativeFiles(rows);
      const cols = [["rank", "#"], ["path", "take (source file)"], ["label", "label"], ["score", "score"], ["reason", "why"], ["kth_distance", `distance to ${k.value}th`], ["distance_z", "distance z"], ["log_energy", "log energy"], ["energy_z", "energy z"], ["glitch_score", "glitch score"], ["glitch_frames", "glitch frames"]];
      out.replaceChildren(
        el("p", { class: "muted", id: "ofs" }, `Scored under ${used}.`),
        ...notes.map((t) => el("p", { class: "note" }, "note: " + t)),
        el("table", { class: "data", id: "otable" },
          el("thead", {}, el("tr", {}, cols.map(([, t]) => el("th", {}, t)))),
          el("tbody", {}, rows.map((r, i) => el("tr", { dataset: { id: r.id } }, cols.map(([c]) =>
            c === "path" ? el("td", { title: String(r.path || r.name) }, FMD.takeLink(r.id, files[i])) :
            el("td", { class: typeof r[c] === "number" ? "num" : null }, FMD.fmt(r[c]))))))));
      document.body.dataset.ready = "1";
    } catch (e) { FMD.showError(out, e); }
  }
  // source files relative to the folder they share (names repeat across sources), else the take's name
  function relativeFiles(rows) {
    const paths = rows.map((r) => (typeof r.path === "string" && r.path ? r.path.replace(/\\/g, "/") : ""));
    const real = paths.filter(Boolean);
    let common = real.length ? real[0].split("/").slice(0, -1) : [];
    for (const p of real) {
      const parts = p.split("/");
      let i = 0;
      while (i < common.length && i < parts.length - 1 && common[i] === parts[i]) i++;
      common = common.slice(0, i);
    }
    return rows.map((r, i) => (paths[i] ? paths[i].split("/").slice(common.length).join("/") : String(r.name)));
  }
  for (const x of [fs, k, n, skelSel].filter(Boolean)) x.addEventListener("change", load);
  load();
})();
