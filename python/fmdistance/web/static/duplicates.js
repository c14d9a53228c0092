// Duplicates page: the library's groups of copies as `fmdistance duplicates` finds them (kind and evidence
// of each pair, the thresholds printed); "Play" shows the two takes side by side on one clock, the shorter
// one (a trimmed copy) starting at its offset into the longer.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("duplicates");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Duplicates"));
  const out = el("div", { id: "dupes" }, el("p", { class: "spinner" }, "Finding copies (each candidate pair is read and compared frame by frame)..."));
  const stage = el("div", { id: "stage" });
  main.append(el("p", { class: "muted" }, "Copies of one take: the same decoded motion (exact), in another format, frame rate or rig, a trimmed piece, a left-right mirror image, or nearly the same motion (near). ",
    el("a", { href: "/map?copies=1" }, "See them on the map"), "."), stage, out);
  let d;
  try { d = await FMD.api("/api/duplicates"); } catch (e) { FMD.showError(out, e); return; }
  const th = d.thresholds;
  const clock = new Player.Clock();
  const transport = el("div", { class: "controls" });
  async function play(p) {
    stage.replaceChildren(el("h2", {}, `Group ${p.group}: ${p.kind}`), transport, el("p", { class: "spinner" }, "Loading both takes..."));
    for (const v of [...clock.views]) clock.remove(v);
    try {
      const [pa, pb] = await Promise.all([p.a, p.b].map((id) => FMD.api(`/api/takes/${encodeURIComponent(id)}/poses`).then(FMD.decodePoses)));
      const boxA = el("div", { class: "player", id: "player-a", style: "height:320px" });
      const boxB = el("div", { class: "player", id: "player-b", style: "height:320px" });
      const grid = el("div", { style: "display:grid;grid-template-columns:1fr 1fr;gap:.6em" },
        el("div", {}, boxA, el("div", { class: "muted" }, FMD.takeLink(p.a, p.path_a || p.name_a))),
        el("div", {}, boxB, el("div", { class: "muted" }, FMD.takeLink(p.b, p.path_b || p.name_b), p.offset_s ? ` (from ${p.offset_s.toFixed(2)} s of the other)` : "")));
      stage.replaceChildren(el("h2", {}, `Group ${p.group}: ${p.kind}`), el("p", { class: "muted" }, p.evidence), transport, grid);
      const va = new Player.View(boxA, pa, { name: p.name_a });
      const vb = new Player.View(boxB, pb, { name: p.name_b });
      const offset = p.offset_s || 0;
      // b plays at the clock's time less its offset: the trimmed copy moves as the longer take does
      const shifted = { draw: (t) => vb.draw(Math.min(Math.max(t - offset, 0), pb.duration)) };
      clock.duration = Math.max(pa.duration, pb.duration + offset);
      clock.add(va); clock.add(shifted);
      clock.seek(offset);
      const time = el("span", { id: "dtime", class: "muted" });
      const btn = el("button", { id: "dplay", onclick: () => clock.toggle() }, "Play");
      clock.onTime((t) => { time.textContent = `${t.toFixed(2)} s (second take at ${Math.max(t - offset, 0).toFixed(2)} s)`; btn.textContent = clock.playing ? "Pause" : "Play"; });
      transport.replaceChildren(btn, time);
      clock.play();
      document.body.dataset.playing = `${p.a}:${p.b}`;
    } catch (e) { FMD.showError(stage, e); }
  }
  const groups = new Map();
  for (const p of d.pairs) { if (!groups.has(p.group)) groups.set(p.group, []); groups.get(p.group).push(p); }
  const cols = [["kind", "kind"], ["path_a", "take"], ["path_b", "copy"], ["frame_error", "frame error"], ["offset_s", "offset (s)"], ["evidence", "evidence"]];
  out.replaceChildren(
    el("p", { id: "dsummary" }, `${d.pairs.length} pairs of copies in ${d.groups} groups. Thresholds: candidates under ${th.candidate_ratio} x the typical neighbour distance ${FMD.fmt(th.typical_distance)} (${th.feature_set}); copy frame error <= ${th.copy_tolerance}, near <= ${th.near_tolerance}.`),
    ...d.notes.map((t) => el("p", { class: "note" }, "note: " + t)),
    ...[...groups.entries()].map(([g, pairs]) => el("div", { class: "card group", dataset: { group: String(g) } },
      el("b", {}, `Group ${g}`),
      el("table", { class: "data" },
        el("thead", {}, el("tr", {}, cols.map(([, t]) => el("th", {}, t)), el("th", {}, ""))),
        el("tbody", {}, pairs.map((p) => el("tr", { dataset: { a: p.a || "", b: p.b || "" } },
          cols.map(([c]) => el("td", { class: typeof p[c] === "number" ? "num" : null },
            c === "path_a" ? FMD.takeLink(p.a, p.path_a || p.name_a) : c === "path_b" ? FMD.takeLink(p.b, p.path_b || p.name_b) : FMD.fmt(p[c]))),
          el("td", {}, p.a && p.b ? el("button", { class: "play", onclick: () => play(p) }, "Play side by side") : ""))))))));
  document.body.dataset.ready = "1";
})();
