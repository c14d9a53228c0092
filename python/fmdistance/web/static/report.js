// Report page: the library's report (fmdistance report), given on the command line or built here.
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("report");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "Report"));
  const box = el("div", { id: "report" });
  main.append(box);
  let timer = null;
  function show(s) {
    const build = el("button", { class: "primary", id: "build", onclick: start }, s.status === "none" ? "Build the report" : "Build it again");
    const parts = [];
    if (s.status === "none") parts.push(el("p", {}, "The report holds the leave-one-out error of all feature sets beside the paper's, the confusion matrix, the PCA curve, the 3-D map, the outliers and the energy of the top outlier. Building it runs the whole sweep (from seconds to minutes, by library size)."), build);
    if (s.status === "building") parts.push(el("p", { class: "spinner" }, "Building the report (the sweep of every feature set)..."));
    if (s.status === "failed") parts.push(el("div", { class: "error" }, "The report could not be built: " + s.error), build);
    if (s.status === "stale") parts.push(el("div", { class: "note" }, "The library changed since this report was built. "), build);
    if (s.url) {
      parts.push(el("p", {}, el("a", { href: s.url, target: "_blank", rel: "noopener" }, "Open the report on its own page"), " \u00b7 ",
        el("a", { href: "/report/files/map3d.html", target: "_blank", rel: "noopener" }, "interactive 3-D map"), " \u00b7 ",
        el("a", { href: "/report/files/report.md" }, "markdown"), s.seconds ? el("span", { class: "muted" }, ` (built in ${s.seconds.toFixed(1)} s)`) : ""));
      parts.push(el("iframe", { class: "report", src: s.url, title: "report" }));
    }
    box.replaceChildren(...parts);
    document.body.dataset.status = s.status;
    if (s.status === "building" && !timer) timer = setInterval(poll, 1500);
    if (s.status !== "building" && timer) { clearInterval(timer); timer = null; }
  }
  async function poll() { try { show(await FMD.api("/api/report")); } catch (e) { FMD.showError(box, e); } }
  async function start() { try { show(await FMD.api("/api/report", { method: "POST" })); } catch (e) { FMD.showError(box, e); } }
  poll();
})();
