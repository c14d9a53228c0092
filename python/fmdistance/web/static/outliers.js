// Outliers page: every take's outlier scores (neighbour distance and total energy), most unusual first.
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
    el("p", { class: "muted" }, "A take is unusual when it is far from its k-th nearest take (distance) or carries far more energy than the rest (noisy captures): ",
      "score = the larger of the two robust z-scores. ", el("a", { href: "/map" }, "See them on the map"), ", or in the ", el("a", { href: "/report" }, "report"), "."),
    el("div", { class: "controls" }, el("label", {}, "Feature set ", fs), el("label", {}, "k ", k), el("label", {}, "show ", n), skelSel ? el("label", {}, "Skeleton ", skelSel) : null), out);
  async function load() {
    out.replaceChildren(el("p", { class: "spinner" }, "Scoring..."));
    const skeleton = skelSel ? skelSel.value : "";
    history.replaceState(null, "", location.pathname + FMD.qs({ feature_set: fs.value, k: k.value, n: n.value, skeleton }));
    try {
      const rows = await FMD.api("/api/outliers" + FMD.qs({ feature_set: fs.value, k: k.value, n: n.value, skeleton }));
      const cols = [["rank", "#"], ["name", "take"], ["label", "label"], ["score", "score"], ["reason", "why"], ["kth_distance", `distance to ${k.value}th`], ["distance_z", "distance z"], ["total_energy", "total energy"], ["energy_z", "energy z"]];
      out.replaceChildren(el("table", { class: "data", id: "otable" },
        el("thead", {}, el("tr", {}, cols.map(([, t]) => el("th", {}, t)))),
        el("tbody", {}, rows.map((r) => el("tr", { dataset: { id: r.id } }, cols.map(([c]) =>
          c === "name" ? el("td", {}, FMD.takeLink(r.id, String(r.name))) :
          el("td", { class: typeof r[c] === "number" ? "num" : null }, FMD.fmt(r[c]))))))));
      document.body.dataset.ready = "1";
    } catch (e) { FMD.showError(out, e); }
  }
  for (const x of [fs, k, n, skelSel].filter(Boolean)) x.addEventListener("change", load);
  load();
})();
