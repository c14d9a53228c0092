// Library page: every entry in a compact table (one line a row), sortable, filterable (text, status, format,
// skeleton, label and each column of the label CSV) and paged, with counts; failed files with their error.
// Everything is done in the browser on the one /api/takes answer: a page of rows is drawn at a time.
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
  const csvCols = data.csv_columns || [];
  const SIZES = [50, 100, 200, 500];
  const size0 = Number(FMD.param("size", "100"));
  const state = {
    q: FMD.param("q", ""), status: FMD.param("status", ""), label: FMD.param("label", null),
    format: FMD.param("format", ""), skeleton: FMD.param("skeleton", ""),
    sort: FMD.param("sort", "name"), desc: FMD.param("desc", "") === "1",
    page: Math.max(0, Number(FMD.param("page", "1")) - 1 || 0), size: SIZES.includes(size0) ? size0 : 100,
    where: Object.fromEntries(csvCols.map((c) => [c, FMD.param("f." + c, "")])),
  };
  // the label CSV's columns beside the label; the library's own (rig, glitch scores...) after the status
  const own = meta.filter((c) => !csvCols.includes(c));
  const COLS = [
    ["name", "Name"], ["label", "Label"], ...csvCols.filter((c) => meta.includes(c)).map((c) => ["meta:" + c, c]),
    ["format", "Format"], ["duration", "Duration"], ["n_frames", "Frames"], ["fps", "FPS"],
    ["skeleton", "Skeleton"], ["status", "Status"], ...own.map((c) => ["meta:" + c, c]), ["error", "Error / notes"],
  ];
  const NUMERIC = new Set(["duration", "n_frames", "fps", ...meta.filter((c) => takes.some((t) => typeof t.metadata[c] === "number")).map((c) => "meta:" + c)]);
  const value = (t, c) => (c.startsWith("meta:") ? t.metadata[c.slice(5)] : t[c]);
  const text = (v) => (v === null || v === undefined ? "" : String(v));

  const options = (values, current, shown) => ["", ...values].map((s) => el("option", { value: s, selected: s === current }, s === "" ? "all" : shown ? shown(s) : s));
  const search = el("input", { type: "search", placeholder: "name, path, label, metadata or error", value: state.q, id: "filter", size: 30 });
  const status = el("select", { id: "status" }, options(["ok", "failed"], state.status));
  const formats = [...new Set(takes.map((t) => t.format).filter(Boolean))].sort();
  const format = el("select", { id: "format" }, options(formats, state.format));
  const skels = [...new Set(takes.map((t) => t.skeleton).filter(Boolean))].sort();
  const skeleton = el("select", { id: "skeleton" }, options(skels, state.skeleton, (s) => s.slice(0, 12)));
  const size = el("select", { id: "pagesize" }, SIZES.map((n) => el("option", { value: n, selected: n === state.size }, String(n))));
  // a filter per column of the label CSV (style, actor, session...) of at most 50 values (free text such as a
  // description is left to the text filter)
  const whereSel = {};
  for (const c of csvCols) {
    const vals = [...new Set(takes.map((t) => text(t.metadata[c])).filter((v) => v !== ""))]
      .sort((a, b) => a.localeCompare(b, undefined, { numeric: true }));
    if (vals.length === 0 || vals.length > 50) continue;
    whereSel[c] = el("select", { id: "where-" + c, dataset: { col: c } }, options(vals, state.where[c]));
  }
  const counts = el("div", { id: "counts", class: "muted" });
  const chips = el("div", { class: "chips", id: "labels" });
  const table = el("table", { class: "data compact", id: "takes" });
  const pager = el("div", { class: "pager", id: "pager" });
  body.replaceChildren(
    el("div", { class: "controls" },
      el("label", {}, "Filter ", search), el("label", {}, "Status ", status), el("label", {}, "Format ", format),
      skels.length > 1 ? el("label", {}, "Skeleton ", skeleton) : null,
      ...Object.entries(whereSel).map(([c, s]) => el("label", {}, c + " ", s)),
      el("label", {}, "Rows per page ", size)),
    chips, counts, el("div", { class: "table-wrap" }, table), pager);

  function labelChips(rows) {
    const n = {};
    for (const t of rows) { const l = t.label || ""; n[l] = (n[l] || 0) + 1; }
    const keys = Object.keys(n).sort((a, b) => (a === "") - (b === "") || a.localeCompare(b));
    chips.replaceChildren(
      el("span", { class: "chip" + (state.label === null ? " on" : ""), onclick: () => { state.label = null; update(); } }, "all labels", el("span", { class: "n" }, rows.length)),
      ...keys.map((l) => el("span", { class: "chip" + (state.label === l ? " on" : ""), dataset: { label: l }, onclick: () => { state.label = state.label === l ? null : l; state.page = 0; update(); } },
        l || "(unlabelled)", el("span", { class: "n" }, n[l]))));
  }

  // what the text filter looks in, lower-cased once
  const hay = new Map(takes.map((t) => [t, [t.name, t.path, t.label, t.error, ...Object.values(t.metadata)].map(text).join("\u0000").toLowerCase()]));
  function filtered(ignoreLabel) {
    const q = state.q.trim().toLowerCase();
    const where = Object.entries(state.where).filter(([c, v]) => v !== "" && whereSel[c]);
    return takes.filter((t) =>
      (!state.status || t.status === state.status) &&
      (!state.format || t.format === state.format) &&
      (!state.skeleton || t.skeleton === state.skeleton) &&
      where.every(([c, v]) => text(t.metadata[c]) === v) &&
      (ignoreLabel || state.label === null || (t.label || "") === state.label) &&
      (!q || hay.get(t).includes(q)));
  }

  function cell(t, c) {
    const v = value(t, c);
    if (c === "name") return el("td", { class: "name", title: t.path || t.name }, FMD.takeLink(t.id, t.name));
    if (c === "duration") return el("td", { class: "num" }, FMD.seconds(v));
    if (c === "fps") return el("td", { class: "num", title: t.fps_source ? `frame rate from: ${t.fps_source}` : null }, FMD.fmt(v), t.fps_source && t.fps_source !== "file" ? el("span", { class: "muted" }, ` (${t.fps_source})`) : null);
    if (c === "n_frames") return el("td", { class: "num" }, FMD.fmt(v));
    if (c === "skeleton") return el("td", { title: v || "" }, v ? v.slice(0, 8) : "");
    if (c === "status") return el("td", { class: "status-" + v }, v);
    if (c === "error") {
      const s = t.error ? (t.error_kind ? t.error_kind + ": " : "") + t.error : (t.warnings || []).join("; ");
      return el("td", { class: t.error ? "err" : "muted", title: s || null }, s);
    }
    const s = FMD.fmt(v);
    return el("td", { class: typeof v === "number" ? "num" : null, title: s.length > 24 ? s : null }, s);
  }

  function compare(key, dir) {
    return (a, b) => {
      const x = value(a, key), y = value(b, key);
      const nx = x === null || x === undefined || x === "", ny = y === null || y === undefined || y === "";
      if (nx || ny) return nx - ny;
      if (typeof x === "number" && typeof y === "number") return dir * (x - y);
      return dir * String(x).localeCompare(String(y), undefined, { numeric: true });
    };
  }

  function update() {
    const base = filtered(true);
    labelChips(base);
    const rows = state.label === null ? base : base.filter((t) => (t.label || "") === state.label);
    rows.sort(compare(state.sort, state.desc ? -1 : 1));
    const ok = rows.filter((t) => t.status === "ok").length;
    const failed = rows.length - ok;
    const labels = new Set(rows.map((t) => t.label).filter(Boolean)).size;
    const total = rows.reduce((s, t) => s + (t.duration || 0), 0);
    counts.replaceChildren(`Showing ${rows.length} of ${takes.length} takes: ${ok} ok, `,
      failed ? el("a", { href: "#", onclick: (e) => { e.preventDefault(); state.status = "failed"; status.value = "failed"; state.page = 0; update(); } }, `${failed} failed`) : "0 failed",
      `; ${labels} label(s); ${(total / 60).toFixed(1)} minutes of motion.`);
    const pages = Math.max(1, Math.ceil(rows.length / state.size));
    state.page = Math.min(state.page, pages - 1);
    const shown = rows.slice(state.page * state.size, (state.page + 1) * state.size);
    const head = el("tr", {}, COLS.map(([c, t]) => el("th", {
      class: c === state.sort ? (state.desc ? "sorted-desc" : "sorted-asc") : null, dataset: { col: c }, title: `sort by ${t}`,
      onclick: () => { if (state.sort === c) state.desc = !state.desc; else { state.sort = c; state.desc = NUMERIC.has(c); } state.page = 0; update(); },
    }, t)));
    const tbody = document.createElement("tbody");
    const frag = document.createDocumentFragment();
    for (const t of shown) frag.appendChild(el("tr", { class: t.status === "failed" ? "failed" : null, dataset: { id: t.id } }, COLS.map(([c]) => cell(t, c))));
    tbody.appendChild(frag);
    table.replaceChildren(el("thead", {}, head), tbody);
    const go = (p) => () => { state.page = p; update(); };
    const first = state.page * state.size + 1, last = state.page * state.size + shown.length;
    pager.replaceChildren(
      el("button", { id: "first", disabled: state.page === 0, onclick: go(0) }, "\u00ab first"),
      el("button", { id: "prev", disabled: state.page === 0, onclick: go(state.page - 1) }, "\u2039 previous"),
      el("span", { id: "pageinfo" }, rows.length ? `rows ${first}\u2013${last} of ${rows.length}, page ${state.page + 1} of ${pages}` : "no rows"),
      el("button", { id: "next", disabled: state.page >= pages - 1, onclick: go(state.page + 1) }, "next \u203a"),
      el("button", { id: "last", disabled: state.page >= pages - 1, onclick: go(pages - 1) }, "last \u00bb"));
    const where = Object.fromEntries(Object.entries(state.where).filter(([c]) => whereSel[c]).map(([c, v]) => ["f." + c, v]));
    const u = FMD.qs({ q: state.q, status: state.status, label: state.label, format: state.format, skeleton: state.skeleton,
      ...where, sort: state.sort !== "name" ? state.sort : "", desc: state.desc ? "1" : "",
      page: state.page ? state.page + 1 : "", size: state.size !== 100 ? state.size : "" });
    history.replaceState(null, "", location.pathname + u);
    document.body.dataset.rows = String(rows.length);
    document.body.dataset.ready = "1";
  }

  search.addEventListener("input", () => { state.q = search.value; state.page = 0; update(); });
  status.addEventListener("change", () => { state.status = status.value; state.page = 0; update(); });
  format.addEventListener("change", () => { state.format = format.value; state.page = 0; update(); });
  skeleton.addEventListener("change", () => { state.skeleton = skeleton.value; state.page = 0; update(); });
  size.addEventListener("change", () => { state.size = Number(size.value); state.page = 0; update(); });
  for (const [c, s] of Object.entries(whereSel)) s.addEventListener("change", () => { state.where[c] = s.value; state.page = 0; update(); });
  update();
})();
