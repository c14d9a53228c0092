"""Helpers of the web tests: a library generated in code, and ``fmdistance serve`` started for real."""

from __future__ import annotations

import dataclasses
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from fmdistance.datasets import synthetic
from fmdistance.io.writers import write_bvh
from fmdistance.library import index_library

XSS_LABEL = '<img src=x onerror="window.__xss=1">wave'
XSS_STEM = "odd<b onclick=x>name&amp;co"  # a file name with markup in it (no slash)
GLITCH_FRAME = 200  # 1-based frame of the glitch take's spike
GLITCH_NAME = "glitch_01"


def build_library(folder: Path) -> dict:
    """A small library: AMC and BVH takes of the six generated classes, a take with a one-frame glitch,
    a take whose name and label hold markup, and one broken file. Returns what the tests need."""
    takes = folder / "takes"
    made = synthetic.write_demo_library(takes, per_class=3, formats=("amc", "bvh"))
    labels = {p.stem: label for p, label in made}
    m = synthetic.make_motion("walk", seed=77)
    m.channels[GLITCH_FRAME - 1, m.skeleton.channel_names.index("lfoot.rx")] += 90.0
    write_bvh(takes / "bvh" / f"{GLITCH_NAME}.bvh", m)
    labels[GLITCH_NAME] = "walk"
    odd = synthetic.write_demo_take(takes / "bvh" / f"{XSS_STEM}.bvh", "wave", seed=5)
    labels[odd.stem] = XSS_LABEL
    (takes / "bvh" / "broken_01.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    lib = folder / "library.fmd"
    index_library([takes], lib, labels=labels, fps=120, progress=False)
    return {"library": lib, "takes": takes, "labels": labels, "n_files": len(made) + 3}


def query_files(folder: Path) -> dict[str, Path]:
    """Files to upload: a BVH, an AMC with its ASF, garbage, and a take too long for a small cap."""
    folder.mkdir(parents=True, exist_ok=True)
    bvh = synthetic.write_demo_take(folder / "query_run.bvh", "run", seed=4242)
    amc = synthetic.write_demo_take(folder / "amc" / "77_01.amc", "kick", seed=4243)
    bad = folder / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition\n}\n")
    return {"bvh": bvh, "amc": amc, "asf": amc.parent / "77.asf", "bad": bad}


class Server:
    """``python -m fmdistance serve`` on 127.0.0.1 and a free port, in its own process."""

    def __init__(self, library: Path, *args: str, timeout: float = 60.0) -> None:
        cmd = [sys.executable, "-m", "fmdistance", "serve", "--library", str(library), "--port", "0", *args]
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy()
        )
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [lines.put(x) for x in self.proc.stdout], daemon=True).start()
        self.stderr: list[str] = []
        threading.Thread(target=lambda: [self.stderr.append(x) for x in self.proc.stderr], daemon=True).start()
        deadline = time.monotonic() + timeout
        self.url = None
        while time.monotonic() < deadline:
            try:
                line = lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            if " at http://" in line:
                self.url = line.split(" at ", 1)[1].split()[0].rsplit("/", 1)[0]
                break
        if self.url is None:
            self.stop()
            raise RuntimeError(f"the server did not start: {''.join(self.stderr)[-2000:]}")
        host_port = self.url.split("//", 1)[1]
        self.host, self.port = host_port.rsplit(":", 1)[0], int(host_port.rsplit(":", 1)[1])

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def decode_poses(d: dict) -> np.ndarray:
    import base64

    q = np.frombuffer(base64.b64decode(d["data"]), dtype="<i2").reshape(d["n_frames"], d["n_points"], 3)
    return np.asarray(d["origin"]) + q * d["scale"]


BIND_NAME = "bind_01"  # a take whose first frames are a bind pose (left out of its profile)
BIND_FRAMES = 3
META_COLUMNS = ["style", "actor", "session", "tempo"]  # the label CSV's other columns, in its order


def build_metadata_library(folder: Path) -> dict:
    """A library indexed with a label CSV of metadata columns (style, actor, session as codes "01"/"02",
    tempo as numbers), a take that starts with a bind pose, two takes of rigs that are not humanoid (a crab
    and a dog) and one broken file. Returns what the tests need."""
    import csv

    import rigs

    takes = folder / "takes"
    made = synthetic.write_demo_library(takes, per_class=2, formats=("bvh",))
    m = synthetic.make_motion("walk", seed=31)
    pose = m.channels[0].copy()
    pose[[c.kind == "rotation" for c in m.skeleton.channels]] = 0.0  # the rig's rest pose, a T-pose
    m = dataclasses.replace(m, channels=np.vstack([np.repeat(pose[None, :], BIND_FRAMES, axis=0), m.channels]))
    write_bvh(takes / "bvh" / f"{BIND_NAME}.bvh", m)
    crab, pos = rigs.crab()
    rigs.write_rig(takes / "rigs" / "crab_01.bvh", crab, positions=pos, seed=1, frames=150)
    dog, pos = rigs.quadruped()
    rigs.write_rig(takes / "rigs" / "dog_01.bvh", dog, positions=pos, seed=2, frames=150)
    (takes / "bvh" / "broken_01.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    rows = [(p.stem, label) for p, label in made] + [(BIND_NAME, "walk")]
    styles = ["calm", "brisk", "jerky"]
    csv_path = folder / "labels.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "label", *META_COLUMNS])
        for i, (stem, label) in enumerate(rows):
            w.writerow([stem, label, styles[i % 3], f"actor{i % 2 + 1}", f"{i % 2 + 1:02d}", 80 + 7.5 * i])
    lib = folder / "library.fmd"
    index_library([takes], lib, labels=csv_path, fps=120, progress=False)
    return {"library": lib, "takes": takes, "csv": csv_path, "rows": rows, "n_files": len(rows) + 3,
            "tempo": {stem: 80 + 7.5 * i for i, (stem, _l) in enumerate(rows)}}


def grow_library(source: Path, out: Path, n_entries: int) -> Path:
    """A library of ``n_entries`` entries made from the entries of ``source`` (each repeated under a path of
    its own; the files themselves are not copied), with label-CSV metadata on every entry: style, actor,
    session and tempo. For the tests and benchmarks of a large Library page."""
    import json

    from fmdistance.library import Library

    base = Library.open(source)
    keep = [i for i, r in enumerate(base.records()) if r["status"] == "ok" and r.get("humanoid") is not False]
    records = [base.records()[i] for i in keep]  # the humans: one rig, as a large capture library has
    skeletons = {base.records()[i]["skeleton_key"]: base.skeleton_of(i) for i in keep}
    styles = ["calm", "brisk", "jerky", "heavy", "light"]
    rows = []
    for i in range(n_entries):
        r = dict(records[i % len(records)])
        stem = f"{i // 100:03d}_{i % 100:02d}"
        r.update(path=str(out.parent / "takes" / f"{i // 100:03d}" / f"{stem}.bvh"), name=stem)
        r["metadata"] = json.dumps({"style": styles[i % 5], "actor": f"actor{i % 7 + 1}",
                                    "session": f"{i % 12 + 1:02d}", "tempo": str(60 + (i * 37) % 120)})  # fmt: skip
        rows.append(r)
    lib = Library(rows, skeletons, path=out, settings=base.settings)
    lib.save()
    return out
