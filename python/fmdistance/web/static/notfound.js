// Not found: say so, and link home.
"use strict";
FMD.header("");
document.getElementById("main").append(FMD.el("h1", {}, "Not found"), FMD.el("p", {}, "There is no such page or library entry here. ", FMD.el("a", { href: "/library" }, "Back to the library"), "."));
