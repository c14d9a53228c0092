// API page: the JSON endpoints, rendered from /api/openapi.json (Swagger UI would need a CDN).
"use strict";
(async () => {
  const { el } = FMD;
  FMD.header("api");
  const main = document.getElementById("main");
  main.append(el("h1", {}, "API"));
  let spec;
  try { spec = await FMD.api("/api/openapi.json"); } catch (e) { FMD.showError(main, e); return; }
  main.append(el("p", {}, spec.info.description || "", " The schema: ", el("a", { href: "/api/openapi.json" }, "/api/openapi.json"), " (OpenAPI ", spec.openapi, ")."));
  for (const [path, ops] of Object.entries(spec.paths)) {
    for (const [method, op] of Object.entries(ops)) {
      const params = (op.parameters || []).map((p) => el("li", {}, el("code", {}, p.name), ` (${p.in}${p.required ? ", required" : ""}) `, p.description || (p.schema && p.schema.type) || ""));
      const body = op.requestBody ? el("li", {}, el("code", {}, "body"), " multipart form: ", Object.keys(((op.requestBody.content || {})["multipart/form-data"] || {}).schema ? (spec.components.schemas[(op.requestBody.content["multipart/form-data"].schema.$ref || "").split("/").pop()] || { properties: {} }).properties : {}).join(", ")) : null;
      main.append(el("div", { class: "card" }, el("b", {}, method.toUpperCase(), " ", el("code", {}, path)), " ", op.summary || "",
        params.length || body ? el("ul", {}, params, body) : null));
    }
  }
  document.body.dataset.ready = "1";
})();
