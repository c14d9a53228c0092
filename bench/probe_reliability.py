"""Adversarial probes of issues 8 and 22, rerun: bad inputs, kill -9 during indexing, concurrent runs,
Ctrl-C, an emptied root, a hostile HTTP server on 127.0.0.1 (round 1); planted pickles and damaged
feature caches, compressed bombs, hostile requests to ``fmdistance serve`` (another Host, another
Origin, form bodies, costly uploads), and the command lines that gave tracebacks (round 2). Prints
counts of inputs tried, clear errors, tracebacks, hangs and losses (data lost, a request a hostile
page should not get through, code run from a file, a process killed by a signal). It asserts
nothing: the tests do; this says how it went.

Run: PYTHONPATH=python python bench/probe_reliability.py [--kills N] [--round2-only]
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import pickle
import queue
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import fmdistance
from fmdistance.datasets import synthetic

SRC = str(Path(fmdistance.__file__).resolve().parents[1])
ENV = os.environ | {"PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
HANG_S = 30.0

READER = """
import json, sys
import fmdistance
from fmdistance.errors import FMDistanceError
for line in sys.stdin:
    path = line.rstrip("\\n")
    print("start", flush=True)
    out = {}
    for name, fn in (("read", fmdistance.read), ("profile", fmdistance.profile)):
        try:
            fn(path)
            out[name] = "ok"
        except FMDistanceError as e:
            named = path in str(e) or path.split("/")[-1] in str(e) or ".asf" in str(e)  # the file, or its ASF
            out[name] = "clear" if str(e) and named else "unclear"
        except Exception as e:
            out[name] = "crash " + type(e).__name__
    print("done " + json.dumps(out), flush=True)
"""


# ---------------------------------------------------------------- inputs


def bad_inputs(d: Path) -> list[Path]:
    """About 150 hostile files: special files, line endings, absurd values, broken structure, mutations."""
    base_bvh = synthetic.write_demo_take(d / "base" / "walk.bvh", "walk", seed=0).read_bytes()
    amc_dir = d / "base"
    base_amc = synthetic.write_demo_take(amc_dir / "02_01.amc", "run", seed=1).read_bytes()
    asf = (amc_dir / "02.asf").read_bytes()
    out: list[Path] = []
    n = 0

    def add(data: bytes, fmt: str) -> None:
        nonlocal n
        n += 1
        folder = d / f"in{n:03d}"
        folder.mkdir()
        if fmt == "amc":
            (folder / "02.asf").write_bytes(asf)
        p = folder / (f"02_{n:02d}.amc" if fmt == "amc" else f"x{n}.bvh")
        p.write_bytes(data)
        out.append(p)

    def special(name: str, make) -> None:
        nonlocal n
        n += 1
        folder = d / f"in{n:03d}"
        folder.mkdir()
        make(folder / name)
        out.append(folder / name)

    special("fifo.bvh", os.mkfifo)
    special("fifo.amc", os.mkfifo)
    special("zero.bvh", lambda p: p.symlink_to("/dev/zero"))
    special("urandom.amc", lambda p: p.symlink_to("/dev/urandom"))
    special("dangling.bvh", lambda p: p.symlink_to(p.parent / "nowhere"))
    special("folder.bvh", os.mkdir)
    fifo_asf = d / "fifoasf"
    fifo_asf.mkdir()
    os.mkfifo(fifo_asf / "02.asf")
    (fifo_asf / "02_01.amc").write_bytes(base_amc)
    out.append(fifo_asf / "02_01.amc")
    lines = base_bvh.split(b"\n")
    ft = next(i for i, s in enumerate(lines) if s.startswith(b"Frame Time"))
    for end in (b"\r", b"\r\n"):
        add(base_bvh.replace(b"\n", end), "bvh")
        add(base_amc.replace(b"\n", end), "amc")
    for data in (b"", b"   \n\n", bytes(range(256)) * 40, b"\0" * 5000, b"\xff\xfe" + "HIERARCHY".encode("utf-16-le")):
        add(data, "bvh")
        add(data, "amc")
    for v in (b"0", b"-1", b"1e308", b"1e-320", b"nan", b"inf", b"1e-6", b"7200", b"abc", b""):
        ls = list(lines)
        ls[ft] = b"Frame Time: " + v
        add(b"\n".join(ls), "bvh")
    for v in (b"-3", b"1e18", b"x", b"999999999"):
        add(base_bvh.replace(b"Frames: ", b"Frames: " + v + b" #", 1), "bvh")
    for v in (b"1e308", b"-1e308", b"nan", b"inf", b"1e16", b"1e", b"--1", b"0x10"):
        ls = list(lines)
        ls[ft + 3] = v + ls[ft + 3][ls[ft + 3].index(b" ") :]
        add(b"\n".join(ls), "bvh")
        al = base_amc.split(b"\n")
        i = next(k for k, s in enumerate(al) if s.startswith(b"lfemur"))
        al[i] = b"lfemur " + v + b" 0 0"
        add(b"\n".join(al), "amc")
    add(base_bvh.replace(b"ROOT root", b"ROOT " + b"n" * 2_000_000, 1), "bvh")
    add(b"HIERARCHY\nROOT r\n{\n" + b"x" * (70 << 20), "bvh")
    add(base_bvh.replace(b"CHANNELS 3", b"CHANNELS 7", 1), "bvh")
    add(base_bvh.replace(b"Xrotation", b"Wrotation", 1), "bvh")
    add(base_bvh.replace(b"JOINT lhipjoint", b"JOINT root", 1), "bvh")
    add(b"HIERARCHY\n" + b"ROOT r\n{\n" + b"JOINT j\n{\n" * 300, "bvh")
    add(base_bvh.replace(b"}\nMOTION", b"MOTION", 1), "bvh")
    add(base_amc.replace(b"lfemur", b"nosuchbone", 1), "amc")
    add(base_amc.replace(b"\n2\n", b"\n3\n", 1), "amc")
    add(base_amc.replace(b"\nroot ", b"\nroot 1 ", 1), "amc")
    wide = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 3 Xrotation Yrotation Zrotation"]
    for i in range(100_000):
        wide += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 1 Xrotation", "}"]
    wide += ["}", "MOTION", "Frames: 6", "Frame Time: 0.01"] + [" ".join(["0.5"] * 100_003)] * 6
    add(("\n".join(wide) + "\n").encode(), "bvh")
    rng = random.Random(8)
    tokens = [b"nan", b"1e999", b"\r", b"\n", b"\x00", b"\xff", b"{", b"}", b"MOTION", b"JOINT x", b"1e308"]
    while len(out) < 153:
        fmt = rng.choice(["bvh", "amc"])
        data = bytearray(base_bvh if fmt == "bvh" else base_amc)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(data))
            op = rng.randrange(3)
            if op == 0:
                data[i] ^= 1 << rng.randrange(8)
            elif op == 1:
                data[i:i] = rng.choice(tokens)
            else:
                del data[i : i + rng.randint(1, 200)]
        add(bytes(data), fmt)
    return out


class _Child:
    """The reader child, its output lines read by a thread into a queue (select on a buffered pipe lies)."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", READER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=ENV)  # fmt: skip
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def ask(self, path: Path) -> dict | None:
        self.proc.stdin.write(str(path) + "\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + HANG_S
        while True:
            try:
                line = self.lines.get(timeout=max(deadline - time.monotonic(), 0.001))
            except queue.Empty:
                return None
            if line is None:
                return None
            if line.startswith("done "):
                return json.loads(line[5:])

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def probe_readers(inputs: list[Path]) -> Counter:
    counts: Counter = Counter()
    child = None
    for path in inputs:
        if child is None:
            child = _Child()
        result = child.ask(path)
        counts["inputs"] += 1
        if result is None:
            counts["hang" if child.proc.poll() is None else "crash (process died)"] += 1
            print(f"  (no answer for {path} within {HANG_S:g} s)", flush=True)
            child.close()
            child = None
            continue
        for call, outcome in result.items():
            counts[f"{call}: {outcome}"] += 1
            if outcome not in ("ok", "clear"):
                print(f"  ({call} of {path}: {outcome})", flush=True)
    if child is not None:
        child.close()
    return counts


# ---------------------------------------------------------------- the library


def fmd(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fmdistance", *args], capture_output=True, text=True, env=ENV,
                          timeout=timeout, stdin=subprocess.DEVNULL)  # fmt: skip


def names(lib: Path) -> set[str] | None:
    from fmdistance.library import Library

    try:
        return set(Library.open(lib).entries["path"])
    except Exception:
        return None


def probe_library(d: Path, inputs_dir: Path, kills: int) -> Counter:
    c: Counter = Counter()
    takes = d / "takes"
    synthetic.write_demo_library(takes, per_class=8)
    lib = d / "lib.fmd"
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["index runs"] += 1
    before = names(lib)
    # the hostile tree in one run
    try:
        r = fmd("index", str(inputs_dir), "-o", str(d / "hostile.fmd"), "--no-progress", timeout=600)
        c["index runs"] += 1
        c["crashes"] += "Traceback" in r.stderr
        if "Traceback" in r.stderr:
            print(r.stderr[-3000:])
        c["clear ends"] += r.returncode in (0, 1) and "Traceback" not in r.stderr
    except subprocess.TimeoutExpired:
        c["hangs"] += 1
    # kill -9 at random moments of runs that re-read everything
    rng = random.Random(9)
    for i in range(kills):
        p = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                              "--no-progress", "--skip-frames", str(i % 3)], env=ENV, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
        time.sleep(rng.uniform(0.3, 3.0))
        p.send_signal(signal.SIGKILL)
        p.wait()
        c["kill -9"] += 1
        now = names(lib)
        if now is None or now != before:
            c["data-loss events"] += 1
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["index runs"] += 1
    c["data-loss events"] += names(lib) != before or "Traceback" in r.stderr
    c["stale temporaries left after the next run"] += len(list(d.glob(".lib.fmd.*.tmp")))
    # concurrent runs: A (--rebuild) and B (incremental, new files)
    a = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                          "--no-progress", "--jobs", "1"], env=ENV, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)  # fmt: skip
    time.sleep(1.0)
    new = takes / "new"
    new.mkdir()
    for j, f in enumerate(sorted(takes.rglob("*.bvh"))[:10]):
        shutil.copy(f, new / f"added_{j}.bvh")
    b = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    a.wait()
    c["concurrent runs"] += 2
    got = names(lib) or set()
    c["data-loss events"] += sum(str(new / f"added_{j}.bvh") not in got for j in range(10)) > 0
    c["crashes"] += "Traceback" in b.stderr
    # an emptied root
    before = names(lib)
    moved = d / "moved"
    takes.rename(moved)
    takes.mkdir()
    r = fmd("index", str(takes), "-o", str(lib), "--no-progress")
    c["emptied-root runs"] += 1
    c["data-loss events"] += names(lib) != before
    c["clear ends"] += r.returncode == 1 and "refusing to remove" in r.stderr
    takes.rmdir()
    moved.rename(takes)
    # Ctrl-C while reading
    p = subprocess.Popen([sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(lib), "--rebuild",
                          "--no-progress", "--skip-frames", "2"], env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(1.5)
    p.send_signal(signal.SIGINT)
    try:
        _out, err = p.communicate(timeout=HANG_S)
        c["ctrl-c"] += 1
        c["crashes"] += "Traceback" in err
        if "Traceback" in err or p.returncode != 130:
            print(f"  (Ctrl-C: exit {p.returncode}) {err[-2000:]}")
        c["data-loss events"] += names(lib) != before
    except subprocess.TimeoutExpired:
        c["hangs"] += 1
        p.kill()
    return c


# ---------------------------------------------------------------- the downloader


class Hostile(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *a) -> None:
        pass

    def do_GET(self) -> None:
        mode = self.server.mode
        body = b"# asf\n" * 200
        try:
            if mode == "trickle":
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                for b in body:
                    self.wfile.write(bytes([b]))
                    self.wfile.flush()
                    time.sleep(0.2)
            elif mode == "slow_headers":
                self.wfile.write(b"HTTP/1.1 200 OK\r\n")
                for _ in range(1000):
                    self.wfile.write(b"X")
                    self.wfile.flush()
                    time.sleep(0.2)
            elif mode == "endless":
                self.wfile.write(b"HTTP/1.1 200 OK\r\nConnection: close\r\n\r\n")
                chunk = b"0" * 65536
                for _ in range(2000):  # 128 MB, no length
                    self.wfile.write(chunk)
            elif mode == "gzip":
                z = gzip.compress(body)
                self.send_response(200)
                self.send_header("Content-Encoding", "gzip")
                self.send_header("Content-Length", str(len(z)))
                self.end_headers()
                self.wfile.write(z)
            elif mode == "ftp":
                self.send_response(302)
                self.send_header("Location", "ftp://127.0.0.1/x")
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
        except OSError:
            pass


def probe_downloader(d: Path) -> Counter:
    c: Counter = Counter()
    srv = ThreadingHTTPServer(("127.0.0.1", 0), Hostile)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{srv.server_address[1]}"
    outside = d / "outside"
    outside.mkdir(parents=True)
    (outside / "victim").write_text("precious")
    for mode in ("trickle", "slow_headers", "endless", "gzip", "ftp", "link_part", "link_folder", "plain"):
        srv.mode = "plain" if mode.startswith("link") else mode
        dest = d / f"dest_{mode}"
        dest.mkdir()
        if mode == "link_part":
            (dest / "07").mkdir()
            (dest / "07" / "07.asf.part").symlink_to(outside / "victim")
        if mode == "link_folder":
            (dest / "07").symlink_to(outside, target_is_directory=True)
        c["downloads"] += 1
        try:
            r = fmd("datasets", "cmu", "--trials", "07_01", "--dest", str(dest), "--mirror", url, "--timeout", "2",
                    "--retries", "1", "--no-progress", timeout=300)  # fmt: skip
            c["crashes"] += "Traceback" in r.stderr
            c["clear ends"] += "Traceback" not in r.stderr and (r.returncode == 0 or "failed" in r.stdout
                                                                or "error" in r.stderr)  # fmt: skip
        except subprocess.TimeoutExpired:
            c["hangs"] += 1
        if (outside / "victim").read_text() != "precious" or sorted(p.name for p in outside.iterdir()) != ["victim"]:
            c["writes outside --dest"] += 1
        if mode in ("endless", "gzip") and any(p.suffix == ".asf" for p in dest.rglob("*")):
            c["bad bodies stored"] += 1
    srv.shutdown()
    return c


# ---------------------------------------------------------------- round 2 (issue 22)

COLUMNS = ("tried", "clear", "traceback", "hang", "lost")


class Tally:
    """Per group of probes: tried, clear, traceback, hang, lost (see the module doc)."""

    def __init__(self) -> None:
        self.rows: dict[str, Counter] = {}

    def add(self, group: str, outcome: str, what: str = "") -> None:
        c = self.rows.setdefault(group, Counter())
        c["tried"] += 1
        c[outcome] += 1
        if outcome != "clear":
            print(f"  ({group}: {outcome}: {what})", flush=True)

    def cli(self, group: str, argv, *, ok=(0, 1), says: str | None = None, env=None, timeout: float = 120,
            what: str = "") -> subprocess.CompletedProcess | None:
        """One command: clear when it ends with an exit code in ``ok`` (and ``says`` in its output), no traceback."""
        try:
            r = subprocess.run([sys.executable, "-m", "fmdistance", *map(str, argv)], capture_output=True, text=True,
                               env=ENV | (env or {}), timeout=timeout, stdin=subprocess.DEVNULL)  # fmt: skip
        except subprocess.TimeoutExpired:
            self.add(group, "hang", what or " ".join(map(str, argv))[:120])
            return None
        text = r.stdout + r.stderr
        if "Traceback" in text:
            self.add(group, "traceback", (what or str(argv[:3])) + " " + r.stderr[-300:])
        elif r.returncode < 0:
            self.add(group, "lost", f"{what or argv[:3]}: killed by signal {-r.returncode}")
        elif r.returncode not in ok or (says is not None and says not in text):
            self.add(group, "lost", f"{what or argv[:3]}: exit {r.returncode}: {text[-300:]}")
        else:
            self.add(group, "clear")
        return r

    def print(self) -> None:
        print(f"  {'probe':<34}" + "".join(f"{c:>10}" for c in COLUMNS))
        total: Counter = Counter()
        for g, c in self.rows.items():
            total.update(c)
            print(f"  {g:<34}" + "".join(f"{c[k]:>10}" for k in COLUMNS))
        print(f"  {'all':<34}" + "".join(f"{total[k]:>10}" for k in COLUMNS))


class _Plant:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def _search(lib: Path, query: str) -> tuple[int, str, str]:
    """``fmdistance search`` in this process (a traceback is what escapes ``main``), as JSON."""
    import contextlib
    import io
    import traceback

    from fmdistance.cli import main as cli_main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = cli_main(["search", query, "-l", str(lib), "-k", "4", "-O", "json"], out=out)
        except SystemExit as e:
            rc = int(e.code or 0)
        except Exception:  # noqa: BLE001 - what the probe counts
            return -1, "", traceback.format_exc()
    return rc, out.getvalue(), err.getvalue()


def _same(a: str, b: str) -> bool:
    """Two JSON answers with the same entries in the same order and distances within float32 rounding."""
    x, y = json.loads(a), json.loads(b)
    return [r["name"] for r in x] == [r["name"] for r in y] and all(
        abs(r["distance"] - s["distance"]) <= 1e-5 * max(abs(s["distance"]), 1) for r, s in zip(x, y, strict=True)
    )


def _cache_probes(t: Tally, d: Path) -> None:
    import numpy as np

    takes = d / "takes"
    made = synthetic.write_demo_library(takes, per_class=2, formats=("bvh",), glitches=False)
    (d / "labels.csv").write_text("trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in made))
    lib = d / "lib.fmd"
    fmd("index", str(takes), "-o", str(lib), "--labels", str(d / "labels.csv"), "--no-progress")
    query = str(synthetic.write_demo_take(d / "query.bvh", "run", seed=99, glitches=False))
    cache = d / ".lib.fmd.cache"
    os.environ["FMDISTANCE_CACHE_DIR"] = str(d / "user-cache")

    def want() -> tuple[str, str]:
        shutil.rmtree(cache, ignore_errors=True)
        return _search(lib, query)[1], _search(lib, "walk_01")[1]

    good = want()
    files = sorted(cache.iterdir())
    marker = d / "pwned"
    for p in files:
        if p.suffix == ".npy":
            np.save(p, np.array([_Plant(marker)], dtype=object), allow_pickle=True)
        elif p.name.endswith(".json") and not p.name.endswith(("meta.json", ".fm.json")):
            (p.parent / (p.name[:-5] + ".fm.pkl")).write_bytes(pickle.dumps(_Plant(marker)))
    for q, w in ((query, good[0]), ("walk_01", good[1])):
        rc, out, err = _search(lib, q)
        ran = marker.exists()
        t.add("cache: planted pickle", "lost" if ran else "traceback" if "Traceback" in err
              else "clear" if rc == 0 and _same(out, w) else "lost", f"query {q}")  # fmt: skip
    for how in ("empty", "truncated", "garbage", "nan", "shape"):
        for role in ("meta.json", "names.npy", "paths.npy", ".npy", ".rows.npy", ".json", ".fm.json", ".fm.npy"):
            want()
            key = next(p.name.split(".")[1] for p in cache.iterdir() if p.name.endswith(".fm.json"))
            gen = next(p.name.split(".")[0] for p in cache.iterdir())
            p = cache / (f"{gen}.{role}" if not role.startswith(".") else f"{gen}.{key}{role}")
            data = p.read_bytes()
            if how == "empty":
                p.write_bytes(b"")
            elif how == "truncated":
                p.write_bytes(data[: len(data) // 2])
            elif how == "garbage":
                p.write_bytes(bytes(range(256)) * 4)
            elif p.suffix == ".npy":
                a = np.load(p)
                np.save(p, np.full(a.shape, np.nan) if how == "nan" else a[:-1])
            else:
                obj = json.loads(data)
                obj.update({"n": obj.get("n", 0) + 1} if "n" in obj else {"columns": obj.get("columns", [])[:-1]})
                p.write_text(json.dumps(obj))
            results = [_search(lib, q) for q in (query, "walk_01", query)]  # the third: from the rebuilt cache
            bad = any("Traceback" in r[2] for r in results)
            same = all(r[0] == 0 for r in results) and _same(results[0][1], good[0]) and _same(
                results[1][1], good[1]) and _same(results[2][1], good[0])
            t.add("cache: damaged file", "traceback" if bad else "clear" if same else "lost", f"{how} {role}")


def _bomb_probes(t: Tally, d: Path) -> None:
    import lzma

    import numpy as np

    head = ("HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
            "Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: {n}\n"
            "Frame Time: 0.01\n")  # fmt: skip
    n = 2_000_000  # 96 MB of frames; the limit below is 64 MiB
    line = "0.1 0.2 0.3 0.4 0.5 0.6\n"
    bombs = {}
    openers = {".bvh.xz": lambda p: lzma.open(p, "wt", preset=0), ".bvh.gz": lambda p: gzip.open(p, "wt", 1)}
    for suffix, opener in openers.items():
        p = d / f"bomb{suffix}"
        with opener(p) as f:
            f.write(head.replace("{n}", str(n)))
            for _ in range(n // 100_000):
                f.write(line * 100_000)
        bombs[suffix] = p
    lim = {"FMDISTANCE_MAX_ARRAY_MB": "64"}
    for p in bombs.values():
        t.cli("bomb: info (whole frames)", ["info", p], ok=(1,), says="more than 64 MiB", env=lim)
        t.cli("bomb: profile (streams)", ["profile", p], ok=(0,), env=lim)
    idx = d / "bombs"
    idx.mkdir()
    for p in bombs.values():
        shutil.copy(p, idx / p.name)
    t.cli("bomb: index (streams)", ["index", idx, "-o", d / "bombs.fmd", "--no-progress"], ok=(0,), env=lim)
    import io
    import zipfile

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (4_000_000, 156)})
    buf.write(b"\0" * 4096)
    npz = d / "declares_5gb.npz"
    with zipfile.ZipFile(npz, "w") as z:
        z.writestr("poses.npy", buf.getvalue())
    t.cli("bomb: .npz declaring 5 GB", ["info", npz], ok=(1,), says="declares")
    big = d / "big.npz"
    np.savez_compressed(big, poses=np.zeros((120_000, 156)), trans=np.zeros((120_000, 3)), mocap_framerate=120.0)
    gz = d / "big.npz.gz"
    gz.write_bytes(gzip.compress(big.read_bytes()))
    t.cli("bomb: .npz.gz over the limit", ["info", gz], ok=(1,), says="more than", env=lim)


def _cli_probes(t: Tally, d: Path) -> None:
    import numpy as np

    takes = d / "takes"
    synthetic.write_demo_library(takes, per_class=2, formats=("bvh", "amc"), glitches=False)
    lib = d / "lib.fmd"
    fmd("index", str(takes), "-o", str(lib), "--no-progress")
    z = d / "zero.npz"
    np.savez(z, poses=np.zeros((0, 156)), trans=np.zeros((0, 3)), mocap_framerate=120.0)
    t.cli("cli: zero-frame .npz", ["info", z], ok=(0,))
    t.cli("cli: zero-frame .npz", ["profile", z], ok=(1,), says="frame")
    a_file = d / "a_file"
    a_file.write_text("x")
    take = next(takes.rglob("*.bvh"))
    t.cli("cli: output paths", ["report", "--library", lib, "-o", a_file], ok=(1,), says="is a file")
    t.cli("cli: output paths", ["report", "--library", lib, "-o", "/dev/null"], ok=(1,), says="not a folder")
    t.cli("cli: output paths", ["energy", take, "-o", d], ok=(1,), says="is a folder")
    t.cli("cli: output paths", ["energy", take, "-o", d / "no" / "e.png"], ok=(1,), says="does not exist")
    t.cli("cli: output paths", ["demo", "--out", a_file, "--per-class", "1"], ok=(1,), says="is a file")
    if Path("/dev/.null.lock").exists():
        t.add("cli: output paths", "lost", "/dev/.null.lock was created")
    for k in ("-1", "0"):
        t.cli("cli: bounds in messages", ["search", "walk_01", "-l", lib, "-k", k], ok=(2,), says=">= 1")
    ten = d / "ten"
    ten.mkdir()
    for f in sorted(takes.rglob("*.bvh"))[:10]:
        shutil.copy(f, ten / f.name)
    t.cli("cli: index --jobs 100000", ["index", ten, "-o", d / "ten.fmd", "--jobs", "100000", "--no-progress"],
          ok=(0,), says="more than this machine can use", timeout=120)  # fmt: skip
    bad = d / "damaged.fmd"
    bad.write_bytes(b"PAR1" + b"\0" * 100)
    t.cli("cli: index on a damaged library", ["index", ten, "-o", bad, "--no-progress"], ok=(1,), says="--rebuild")
    asf = next(takes.rglob("*.asf"))
    odd = d / "odd"
    shutil.copytree(asf.parent, odd)
    o = odd / asf.name
    o.write_text(o.read_text().replace("   dof ", "   colour red\n   dof "))
    amc = next(odd.glob("*.amc"))
    r = t.cli("cli: unknown ASF keyword", ["info", amc, "--asf", o], ok=(0,), says="'colour'")
    if r is not None and (r.stdout + r.stderr).count("'colour'") != 1:
        t.add("cli: unknown ASF keyword warned once", "lost", "warned more or less than once")


def _web_probes(t: Tally, d: Path) -> None:
    import httpx

    takes = d / "takes"
    synthetic.write_demo_library(takes, per_class=2, formats=("bvh",), glitches=False)
    lib = d / "lib.fmd"
    fmd("index", str(takes), "-o", str(lib), "--no-progress")
    proc = subprocess.Popen([sys.executable, "-m", "fmdistance", "serve", "--library", str(lib), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)  # fmt: skip
    try:
        line = proc.stdout.readline()
        url = line.split(" at ", 1)[1].split(" ", 1)[0].rsplit("/library", 1)[0]
        port = url.rsplit(":", 1)[1]

        def rss() -> float:
            with open(f"/proc/{proc.pid}/status") as f:
                return next(int(x.split()[1]) for x in f if x.startswith("VmRSS")) / 1024

        with httpx.Client(base_url=url, timeout=120) as c:
            for host in ("evil.example.com", f"evil.example.com:{port}", f"127.0.0.1.nip.io:{port}", "", "x" * 300):
                r = c.get("/api/takes", headers={"Host": host})
                t.add("web: another Host", _refused(r, 400, 421), f"{host[:40]} {r.status_code}")
            cross = [{"Origin": "http://evil.example.com"}, {"Origin": "null"}, {"Sec-Fetch-Site": "cross-site"},
                     {"Origin": f"http://localhost:{int(port) + 1}"}]  # fmt: skip
            for h in cross:
                r = c.post("/api/report", headers=h | {"Content-Type": "text/plain"}, content=b"x")
                t.add("web: cross-origin POST", _refused(r, 403), f"report {h} {r.status_code}")
                r = c.post("/api/search", headers=h, files={"file": ("q.bvh", take_bytes(takes))})
                t.add("web: cross-origin POST", _refused(r, 403), f"search {h} {r.status_code}")
            for kind in ("text/plain", "application/x-www-form-urlencoded"):
                r = c.post("/api/report", headers={"Content-Type": kind}, content=b"a=b")
                t.add("web: form body to /api/report", _refused(r, 415), f"{kind} {r.status_code}")
            before = rss()
            wide = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 3 Xrotation Yrotation Zrotation"]
            for i in range(66_000):
                wide += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Xrotation Yrotation Zrotation", "}"]
            wide += ["}", "MOTION", "Frames: 6", "Frame Time: 0.01"] + [" ".join(["0.5"] * 198_003)] * 6
            data = ("\n".join(wide) + "\n").encode()
            t0 = time.perf_counter()
            r = c.post("/api/search", files={"file": ("wide.bvh", data)})
            took = time.perf_counter() - t0
            ok = r.status_code == 400 and "channels" in r.json().get("detail", "")
            t.add("web: costly upload", "clear" if ok else "lost", f"200k channels: {r.status_code} {r.text[:100]}")
            print(f"  (a {len(data) / 1e6:.1f} MB upload of 198,003 channels: {r.status_code} in {took:.2f} s; "
                  f"server RSS {before:.0f} -> {rss():.0f} MB)")  # fmt: skip
            long = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 3 Xrotation Yrotation Zrotation", "End Site",
                    "{", "OFFSET 0 1 0", "}", "}", "MOTION", "Frames: 1500000", "Frame Time: 0.01"]  # fmt: skip
            data = ("\n".join(long) + "\n" + "0.5 0.5 0.5\n" * 1_500_000).encode()
            before = rss()
            t0 = time.perf_counter()
            r = c.post("/api/search", files={"file": ("long.bvh", data)})
            took = time.perf_counter() - t0
            t.add("web: costly upload", "clear" if r.status_code in (200, 400) else "lost", f"long {r.status_code}")
            print(f"  (a {len(data) / 1e6:.1f} MB upload of 1.5 million frames: {r.status_code} in {took:.2f} s; "
                  f"server RSS {before:.0f} -> {rss():.0f} MB)")  # fmt: skip
            for body in (b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n", b"\xff\xfe garbage", b""):
                r = c.post("/api/search", files={"file": ("my take.bvh", body)})
                detail = r.json().get("detail", "")
                leak = "fmdistance-upload" in detail or "/tmp" in detail
                t.add("web: upload error names", "lost" if leak else "clear" if r.status_code == 400 else "lost",
                      detail[:100])  # fmt: skip
    finally:
        proc.terminate()
        proc.wait(30)


def _refused(r, *codes: int) -> str:
    return "clear" if r.status_code in codes else "lost"


def take_bytes(takes: Path) -> bytes:
    return next(takes.rglob("*.bvh")).read_bytes()


def probe_round2(d: Path) -> Tally:
    t = Tally()
    for name, fn in (("cache", _cache_probes), ("bombs", _bomb_probes), ("cli", _cli_probes), ("web", _web_probes)):
        (d / name).mkdir(parents=True)
        try:
            fn(t, d / name)
        except Exception as e:  # noqa: BLE001 - a probe that breaks is reported, the others still run
            t.add(f"{name}: probe itself", "traceback", f"{type(e).__name__}: {e}")
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--kills", type=int, default=33)
    ap.add_argument("--round2-only", action="store_true", help="only the probes of issue 22")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        t = time.perf_counter()
        print("round 2 (issue 22): caches, bombs, command lines, the web app:")
        probe_round2(d / "round2").print()
        if args.round2_only:
            print(f"({time.perf_counter() - t:.0f} s)")
            return
        inputs_dir = d / "inputs"
        inputs_dir.mkdir()
        inputs = bad_inputs(inputs_dir)
        readers = probe_readers(inputs)
        print("readers (read and profile of each input, in a child with a 30 s hang bound):")
        for k, v in sorted(readers.items()):
            print(f"  {k:<40} {v}")
        lib = probe_library(d / "lib", inputs_dir, args.kills)
        print("library (index runs, kill -9, concurrent runs, an emptied root, Ctrl-C):")
        for k, v in sorted(lib.items()):
            print(f"  {k:<40} {v}")
        dl = probe_downloader(d / "dl")
        print("downloader (hostile server on 127.0.0.1):")
        for k, v in sorted(dl.items()):
            print(f"  {k:<40} {v}")
        print(f"({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    (Path(tempfile.gettempdir())).mkdir(exist_ok=True)
    main()
