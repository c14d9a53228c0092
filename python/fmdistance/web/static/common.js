// Shared by every page: the header, API calls, safe DOM building, formatting, pose decoding.
// Every name and label from the library is put into the page as text (textContent), never as HTML.
"use strict";

const FMD = (() => {
  const PAGES = [
    ["library", "Library"], ["map", "Map"], ["search", "Search"],
    ["outliers", "Outliers"], ["label", "Label"], ["duplicates", "Duplicates"], ["report", "Report"],
    ["api", "API"],
  ];

  /** el("a", {href: "/x", class: "c"}, "text", child...): an element; strings become text nodes. */
  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === null || v === undefined || v === false) continue;
      if (k === "class") e.className = v;
      else if (k === "text") e.textContent = v;
      else if (k.startsWith("on") && typeof v === "function") e.addEventListener(k.slice(2), v);
      else if (k === "dataset") Object.assign(e.dataset, v);
      else e.setAttribute(k, v === true ? "" : String(v));
    }
    for (const c of children.flat()) {
      if (c === null || c === undefined || c === false) continue;
      e.appendChild(c instanceof Node ? c : document.createTextNode(String(c)));
    }
    return e;
  }

  /** Escapes text for the few places that take HTML markup (plotly hover labels). */
  function escapeHtml(s) {
    return String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
  }

  class ApiError extends Error {
    constructor(status, detail) { super(detail); this.status = status; }
  }

  async function api(path, options) {
    const r = await fetch(path, options);
    let body = null;
    const text = await r.text();
    try { body = text ? JSON.parse(text) : null; } catch (_) { body = null; }
    if (!r.ok) {
      let detail = body && body.detail !== undefined ? body.detail : text || r.statusText;
      if (Array.isArray(detail)) detail = detail.map((d) => `${(d.loc || []).slice(1).join(".")}: ${d.msg}`).join("; ");
      throw new ApiError(r.status, String(detail));
    }
    return body;
  }

  function qs(params) {
    const u = new URLSearchParams();
    for (const [k, v] of Object.entries(params)) if (v !== null && v !== undefined && v !== "") u.set(k, v);
    const s = u.toString();
    return s ? "?" + s : "";
  }

  let infoPromise = null;
  function library() {
    if (!infoPromise) infoPromise = api("/api/library");
    return infoPromise;
  }

  function header(current) {
    const nav = el("nav", {}, PAGES.map(([p, t]) => el("a", { href: "/" + p, class: p === current ? "here" : null }, t)));
    const lib = el("span", { class: "lib", id: "libname" });
    const h = el("header", { class: "top" }, el("a", { class: "brand", href: "/library" }, "fmdistance"), nav, lib);
    document.body.prepend(h);
    library().then((info) => {
      lib.textContent = `${info.name}: ${info.entries} takes` + (info.failed ? ` (${info.failed} failed)` : "");
      document.title = `${document.title} - ${info.name}`;
    }).catch((e) => { lib.textContent = "library unavailable: " + e.message; });
  }

  /** A red box of one line: the message's first sentence (to 160 characters); the rest under "more". */
  function errorBox(text) {
    const full = String(text ?? "").trim();
    let first = full.split("\n")[0];
    const stop = first.search(/[.;](\s|$)/);
    if (stop > 20) first = first.slice(0, stop);
    if (first.length > 160) first = first.slice(0, first.lastIndexOf(" ", 150) > 60 ? first.lastIndexOf(" ", 150) : 150) + "\u2026";
    const box = el("div", { class: "error", role: "alert", title: full }, el("span", { class: "why" }, first));
    if (first !== full) box.append(el("details", {}, el("summary", {}, "more"), el("div", { class: "full" }, full)));
    return box;
  }

  function showError(where, err) {
    where.replaceChildren(errorBox(err && err.message ? err.message : String(err)));
  }

  function fmt(v, digits = 3) {
    if (v === null || v === undefined || v === "") return "";
    if (typeof v === "number") {
      if (!Number.isFinite(v)) return "";
      if (Number.isInteger(v)) return String(v);
      const a = Math.abs(v);
      if (a !== 0 && (a >= 1e6 || a < 1e-3)) return v.toExponential(digits - 1);
      return v.toFixed(a >= 100 ? 1 : digits > 2 ? 3 : digits);
    }
    return String(v);
  }

  function seconds(s) {
    if (s === null || s === undefined || !Number.isFinite(s)) return "";
    if (s < 60) return s.toFixed(2) + " s";
    const m = Math.floor(s / 60);
    return `${m}:${(s - 60 * m).toFixed(1).padStart(4, "0")}`;
  }

  /** Poses from the API -> {n, p, pos: Float32Array(n * p * 3), ...}. */
  function decodePoses(d) {
    const bin = atob(d.data);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const q = new Int16Array(bytes.buffer);
    const pos = new Float32Array(q.length);
    const [ox, oy, oz] = d.origin, s = d.scale;
    for (let i = 0; i < q.length; i += 3) {
      pos[i] = ox + q[i] * s; pos[i + 1] = oy + q[i + 1] * s; pos[i + 2] = oz + q[i + 2] * s;
    }
    return { ...d, data: undefined, pos, n: d.n_frames, p: d.n_points, duration: Math.max(d.n_frames - 1, 0) / d.fps };
  }

  /** A <select> of feature sets (with the library's list), value `value`. */
  function featureSelect(info, value, id) {
    const s = el("select", { id });
    for (const f of info.feature_sets) s.appendChild(el("option", { value: f, selected: f === value }, f));
    return s;
  }

  function param(name, fallback = null) {
    const v = new URLSearchParams(location.search).get(name);
    return v === null ? fallback : v;
  }

  /** Resolves with Plotly, loading /vendor/plotly.min.js first where the page has not (the Take page
   * loads it only once its first frame is drawn: parsing it would hold playback up). */
  let plotlyPromise = null;
  function plotly() {
    if (window.Plotly) return Promise.resolve(window.Plotly);
    if (!plotlyPromise) {
      plotlyPromise = new Promise((resolve, reject) => {
        const tag = el("script", { src: "/vendor/plotly.min.js" });
        tag.addEventListener("load", () => resolve(window.Plotly));
        tag.addEventListener("error", () => reject(new Error("plotly.js could not be loaded")));
        document.head.appendChild(tag);
      });
    }
    return plotlyPromise;
  }

  function takeLink(id, name, extra) {
    return el("a", { href: `/take/${encodeURIComponent(id)}${extra || ""}` }, name ?? id);
  }

  return { el, escapeHtml, api, ApiError, qs, library, header, showError, errorBox, fmt, seconds, decodePoses, featureSelect, param, takeLink, plotly };
})();
