// Label page: suggested labels for the unlabelled takes (`fmdistance label`), most confident first, with a
// player for the take and its supporting labelled takes; accept, correct or skip each suggestion. Accepted and
// corrected labels are saved at once into the labels file of `serve --labels` (locked, atomic, with a backup).
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("label");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Label"));
  let info;
  try { info = await FMD.library(); } catch (e) { FMD.showError(main, e); return; }
  const fs = FMD.featureSelect(info, FMD.param("feature_set", info.default_feature_set), "fs");
  const threshold = el("input", { type: "number", id: "threshold", min: 0, max: 1, step: 0.05, value: FMD.param("threshold", "0.9"), style: "width:5em" });
  const group = el("input", { type: "text", id: "group", value: FMD.param("group_column", ""), placeholder: "e.g. subject", style: "width:8em" });
  const summary = el("div", { id: "summary", class: "card" });
  const playerCard = el("div", { class: "card", id: "labelplayer", hidden: true });
  const list = el("div", { id: "suggestions" });
  const classes = el("datalist", { id: "classes" });
  main.append(
    el("p", { class: "muted" }, "Each unlabelled take with the label its nearest labelled takes suggest and a confidence calibrated by cross-validation ",
      "(grouped by the column you give, so the confidence is what a new actor or session gets). Below the threshold a take is suggested as unknown. ",
      "Accept or correct a suggestion to save it into the labels file."),
    el("div", { class: "controls" }, el("label", {}, "Feature set ", fs), el("label", {}, "threshold ", threshold), el("label", {}, "group column ", group),
      el("button", { id: "reload", onclick: () => load() }, "Suggest")),
    summary, playerCard, list, classes);

  // ---------------------------------------------------------------- the player: a take and its support, in sync
  let clock = null;
  async function play(row) {
    playerCard.hidden = false;
    if (clock) clock.pause();
    clock = new Player.Clock();
    const playBtn = el("button", { class: "primary", id: "lplay" }, "Play");
    playBtn.addEventListener("click", () => { clock.toggle(); playBtn.textContent = clock.playing ? "Pause" : "Play"; });
    const grid = el("div", { class: "beside" });
    playerCard.replaceChildren(el("b", {}, `${row.name}: suggested ${row.best} (${(100 * row.confidence).toFixed(0)}%), beside its support`), el("div", { class: "controls" }, playBtn), grid);
    const takes = [{ id: row.id, name: `${row.name} (unlabelled)` }, ...row.support.filter((s) => s.id).map((s) => ({ id: s.id, name: `${s.name} (${row.best})` }))];
    await Promise.all(takes.map(async (t) => {
      const box = el("div", { class: "player", dataset: { id: t.id } });
      grid.append(box);
      try {
        const poses = FMD.decodePoses(await FMD.api(`/api/takes/${encodeURIComponent(t.id)}/poses`));
        clock.duration = Math.max(clock.duration, poses.duration);
        clock.add(new Player.View(box, poses, { name: t.name }));
      } catch (e) { box.replaceChildren(FMD.errorBox(e.message)); }
    }));
    document.body.dataset.player = String(clock.views.length);
  }

  // ---------------------------------------------------------------- saving
  async function save(row, label, tr, how) {
    const status = tr.querySelector(".status");
    status.textContent = "saving...";
    try {
      await FMD.api("/api/label/save", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ labels: { [row.id]: label } }) });
      status.textContent = `${how}: ${label}`;
      tr.dataset.state = "saved";
      for (const b of tr.querySelectorAll("button:not(.play), input")) b.disabled = true;
    } catch (e) { status.replaceChildren(FMD.errorBox(e.message)); tr.dataset.state = "error"; }
  }

  async function load() {
    list.replaceChildren(el("p", { class: "spinner" }, "Calibrating..."));
    const params = { feature_set: fs.value, threshold: threshold.value, group_column: group.value.trim() };
    history.replaceState(null, "", location.pathname + FMD.qs(params));
    let res;
    try { res = await FMD.api("/api/label" + FMD.qs(params)); } catch (e) { summary.replaceChildren(); FMD.showError(list, e); return; }
    classes.replaceChildren(...res.classes.map((c) => el("option", { value: c })));
    const known = res.rows.filter((r) => r.suggestion !== "unknown").length;
    summary.replaceChildren(...[
      el("p", { id: "ece" }, `Expected calibration error ${res.ece === null ? "n/a" : res.ece.toFixed(3)} (${res.protocol}; ${res.n_labelled} labelled takes). `,
        `Suggested ${known} of ${res.rows.length} unlabelled takes at confidence \u2265 ${res.threshold}.`),
      res.labels_file ? null : el("p", { class: "note" }, "note: no labels file (serve --labels CSV): suggestions cannot be saved."),
      el("div", { style: "display:flex;gap:1.5em;flex-wrap:wrap;align-items:flex-start" },
        el("img", { id: "reliability", alt: "reliability diagram", style: "max-width:380px", src: "/api/label/reliability.png" + FMD.qs(params) }),
        el("table", { class: "data", id: "coverage", style: "width:auto" },
          el("thead", {}, el("tr", {}, ["confidence \u2265", "takes", "correct"].map((t) => el("th", {}, t)))),
          el("tbody", {}, res.coverage.map((c) => el("tr", {},
            el("td", { class: "num" }, FMD.fmt(c.confidence_at_least)),
            el("td", { class: "num" }, `${(100 * c.coverage).toFixed(0)}% (${c.n})`),
            el("td", { class: "num" }, c.accuracy === null ? "-" : `${(100 * c.accuracy).toFixed(0)}%`))))))].filter(Boolean));
    const cols = ["take", "suggestion", "confidence", "runner-up", "support", "", "label"];
    list.replaceChildren(el("table", { class: "data", id: "ltable" },
      el("thead", {}, el("tr", {}, cols.map((t) => el("th", {}, t)))),
      el("tbody", {}, res.rows.map((r) => {
        const fix = el("input", { type: "text", class: "fix", list: "classes", placeholder: "correct label", style: "width:9em" });
        const tr = el("tr", { dataset: { id: r.id, name: r.name, suggestion: r.suggestion } });
        tr.append(
          el("td", {}, FMD.takeLink(r.id, r.name)),
          el("td", { class: r.suggestion === "unknown" ? "muted" : null }, r.suggestion === "unknown" ? `unknown (${r.best}?)` : r.suggestion),
          el("td", { class: "num" }, `${(100 * r.confidence).toFixed(1)}%`),
          el("td", {}, `${r.runner_up} (${(100 * r.runner_up_confidence).toFixed(1)}%)`),
          el("td", { class: "support" }, r.support.flatMap((s, i) => [i ? ", " : "", s.id ? FMD.takeLink(s.id, s.name) : s.name])),
          el("td", {}, el("button", { class: "play", onclick: () => play(r) }, "play")),
          el("td", {},
            el("button", { class: "accept", disabled: !res.labels_file, onclick: () => save(r, r.best, tr, "accepted") }, `accept ${r.best}`), " ",
            fix, el("button", { class: "correct", disabled: !res.labels_file, onclick: () => { if (fix.value.trim()) save(r, fix.value.trim(), tr, "corrected"); } }, "save"), " ",
            el("button", { class: "skip", onclick: () => { tr.dataset.state = "skipped"; tr.querySelector(".status").textContent = "skipped"; } }, "skip"),
            el("span", { class: "status muted", style: "margin-left:.5em" })));
        return tr;
      }))));
    document.body.dataset.ready = "1";
  }
  load();
})();
