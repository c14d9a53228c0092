// Library page: every entry, sortable and filterable, with counts; failed files with their error.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("library");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Library"), el("div", { id: "body" }, el("p", { class: "spinner" }, "Loading the library...")));
  const body = document.getElementById("body");
  let data;
  try {
    data = await FMD.api("/api/takes");
  } catch (e) { FMD.showError(body, e); return; }

  const takes = data.takes;
  const meta = data.metadata_columns;
  const state = {
    q: FMD.param("q", ""), status: FMD.param("status", ""), label: FMD.param("label", null),
    format: FMD.param("format", ""), skeleton: FMD.param("skeleton", ""),
    sort: FMD.param("sort", "name"), desc: FMD.param("desc", "") === "1", page: 0, size: 200,
  };
  const COLS = [
    ["name", "Name"], ["label", "Label"], ...meta.map((c) => ["meta:" + c, c]),
    ["format", "Format"], ["duration", "Duration"], ["n_frames", "Frames"], ["fps", "FPS"],
    ["skeleton", "Skeleton"], ["status", "Status"], ["error", "Error / notes"],
  ];
  const NUMERIC = new Set(["duration", "n_frames", "fps"]);
  const value = (t, c) => (c.startsWith("meta:") ? t.metadata[c.slice(5)] : t[c]);

  const search = el("input", { type: "search", placeholder: "name, path, label or error", value: state.q, id: "filter", size: 28 });
  const status = el("select", { id: "status" }, ["", "ok", "failed"].map((s) => el("option", { value: s, selected: s === state.status }, s || "all")));
  const formats = [...new Set(takes.map((t) => t.format).filter(Boolean))].sort();
  const format = el("select", { id: "format" }, ["", ...formats].map((s) => el("option", { value: s, selected: s === state.format }, s || "all")));
  const skels = [...new Set(takes.map((t) => t.skeleton).filter(Boolean))].sort();
  const skeleton = el("select", { id: "skeleton" }, ["", ...skels].map((s) => el("option", { value: s, selected: s === state.skeleton }, s ? s.slice(0, 12) : "all")));
  const size = el("select", { id: "pagesize" }, [100, 200, 500, 1000, 100000].map((n) => el("option", { value: n, selected: n === state.size }, n === 100000 ? "all" : String(n))));
  const counts = el("div", { id: "counts", class: "muted" });
  const chips = el("div", { class: "chips", id: "labels" });
  const table = el("table", { class: "data", id: "takes" });
  const pager = el("div", { class: "pager" });
  body.replaceChildren(
    el("div", { class: "controls" },
      el("label", {}, "Filter ", search), el("label", {}, "Status ", status), el("label", {}, "Format ", format),
      skels.length > 1 ? el("label", {}, "Skeleton ", skeleton) : null, el("label", {}, "Rows per page ", size)),
    chips, counts, table, pager);

  function labelChips(rows) {
    const n = {};
    for (const t of rows) { const l = t.label || ""; n[l] = (n[l] || 0) + 1; }
    const keys = Object.keys(n).sort((a, b) => (a === "") - (b === "") || a.localeCompare(b));
    chips.replaceChildren(
      el("span", { class: "chip" + (state.label === null ? " on" : ""), onclick: () => { state.label = null; update(); } }, "all labels", el("span", { class: "n" }, rows.length)),
      ...keys.map((l) => el("span", { class: "chip" + (state.label === l ? " on" : ""), dataset: { label: l }, onclick: () => { state.label = state.label === l ? null : l; state.page = 0; update(); } },
        l || "(unlabelled)", el("span", { class: "n" }, n[l]))));
  }

  function filtered(ignoreLabel) {
    const q = state.q.trim().toLowerCase();
    return takes.filter((t) =>
      (!state.status || t.status === state.status) &&
      (!state.format || t.format === state.format) &&
      (!state.skeleton || t.skeleton === state.skeleton) &&
      (ignoreLabel || state.label === null || (t.label || "") === state.label) &&
      (!q || [t.name, t.path, t.label, t.error, ...Object.values(t.metadata)].some((v) => v !== null && v !== undefined && String(v).toLowerCase().includes(q))));
  }

  function cell(t, c) {
    const v = value(t, c);
    if (c === "name") return el("td", {}, FMD.takeLink(t.id, t.name), t.path ? el("div", { class: "muted", style: "font-size:.82em" }, t.path) : null);
    if (c === "duration") return el("td", { class: "num" }, FMD.seconds(v));
    if (c === "fps") return el("td", { class: "num", title: t.fps_source ? `frame rate from: ${t.fps_source}` : null }, FMD.fmt(v), t.fps_source && t.fps_source !== "file" ? el("span", { class: "muted" }, ` (${t.fps_source})`) : null);
    if (c === "n_frames") return el("td", { class: "num" }, FMD.fmt(v));
    if (c === "skeleton") return el("td", { title: v || "" }, v ? v.slice(0, 8) : "");
    if (c === "status") return el("td", { class: "status-" + v }, v);
    if (c === "error") {
      if (t.error) return el("td", { class: "err" }, (t.error_kind ? t.error_kind + ": " : "") + t.error);
      return el("td", { class: "muted" }, (t.warnings || []).join("; "));
    }
    return el("td", { class: typeof v === "number" ? "num" : null }, FMD.fmt(v));
  }

  function update() {
    const base = filtered(true);
    labelChips(base);
    const rows = state.label === null ? base : base.filter((t) => (t.label || "") === state.label);
    const key = state.sort, dir = state.desc ? -1 : 1;
    rows.sort((a, b) => {
      let x = value(a, key), y = value(b, key);
      const nx = x === null || x === undefined || x === "", ny = y === null || y === undefined || y === "";
      if (nx || ny) return nx - ny;
      if (typeof x === "number" && typeof y === "number") return dir * (x - y);
      return dir * String(x).localeCompare(String(y), undefined, { numeric: true });
    });
    const ok = rows.filter((t) => t.status === "ok").length;
    const failed = rows.length - ok;
    const labels = new Set(rows.map((t) => t.label).filter(Boolean)).size;
    const total = rows.reduce((s, t) => s + (t.duration || 0), 0);
    counts.replaceChildren(`Showing ${rows.length} of ${takes.length} takes: ${ok} ok, `,
      failed ? el("a", { href: "#", onclick: (e) => { e.preventDefault(); state.status = "failed"; status.value = "failed"; update(); } }, `${failed} failed`) : "0 failed",
      `; ${labels} label(s); ${(total / 60).toFixed(1)} minutes of motion.`);
    const pages = Math.max(1, Math.ceil(rows.length / state.size));
    state.page = Math.min(state.page, pages - 1);
    const shown = rows.slice(state.page * state.size, (state.page + 1) * state.size);
    const head = el("tr", {}, COLS.map(([c, t]) => el("th", {
      class: c === state.sort ? (state.desc ? "sorted-desc" : "sorted-asc") : null, dataset: { col: c },
      onclick: () => { if (state.sort === c) state.desc = !state.desc; else { state.sort = c; state.desc = NUMERIC.has(c); } update(); },
    }, t)));
    const tbody = document.createElement("tbody");
    const frag = document.createDocumentFragment();
    for (const t of shown) frag.appendChild(el("tr", { class: t.status === "failed" ? "failed" : null, dataset: { id: t.id } }, COLS.map(([c]) => cell(t, c))));
    tbody.appendChild(frag);
    table.replaceChildren(el("thead", {}, head), tbody);
    pager.replaceChildren(
      el("button", { disabled: state.page === 0, onclick: () => { state.page--; update(); } }, "previous"),
      `page ${state.page + 1} of ${pages}`,
      el("button", { disabled: state.page >= pages - 1, onclick: () => { state.page++; update(); } }, "next"));
    const u = FMD.qs({ q: state.q, status: state.status, label: state.label, format: state.format, skeleton: state.skeleton, sort: state.sort !== "name" ? state.sort : "", desc: state.desc ? "1" : "" });
    history.replaceState(null, "", location.pathname + u);
    document.body.dataset.ready = "1";
  }

  search.addEventListener("input", () => { state.q = search.value; state.page = 0; update(); });
  status.addEventListener("change", () => { state.status = status.value; state.page = 0; update(); });
  format.addEventListener("change", () => { state.format = format.value; state.page = 0; update(); });
  skeleton.addEventListener("change", () => { state.skeleton = skeleton.value; state.page = 0; update(); });
  size.addEventListener("change", () => { state.size = Number(size.value); state.page = 0; update(); });
  update();
})();
