// The 3-D skeleton player: plain canvas 2-D drawing with a small perspective camera (no library).
// A Clock drives any number of views in sync; each view draws one take (joint positions computed
// on the server by forward kinematics) at the clock's time, looping takes shorter than the clock.
// Drag to orbit, wheel to zoom, double-click to reset the camera.
"use strict";

const Player = (() => {
  const COLOURS = { left: "#2f6fdb", right: "#d9442b", centre: "#39414f", "": "#39414f" };

  class Clock {
    constructor() {
      this.t = 0; this.playing = false; this.speed = 1; this.duration = 0;
      this.window = null; this.loopWindow = false;
      this.views = []; this.listeners = [];
      this._last = null;
      this._tick = this._tick.bind(this);
      requestAnimationFrame(this._tick);
    }
    add(view) { this.views.push(view); view.draw(this.t); }
    remove(view) { this.views = this.views.filter((v) => v !== view); }
    onTime(fn) { this.listeners.push(fn); }
    play() { if (this.t >= this.duration - 1e-9) this.t = this.window && this.loopWindow ? this.window[0] : 0; this.playing = true; this._emit(); }
    pause() { this.playing = false; this._emit(); }
    toggle() { if (this.playing) this.pause(); else this.play(); }
    seek(t) { this.t = Math.max(0, Math.min(t, this.duration)); this._render(); }
    _emit() { for (const fn of this.listeners) fn(this.t, this); }
    _render() { for (const v of this.views) v.draw(this.t); this._emit(); }
    _tick(now) {
      if (this._last !== null && this.playing) {
        let t = this.t + ((now - this._last) / 1000) * this.speed;
        if (this.window && this.loopWindow) {
          const [a, b] = this.window;
          if (t > b || t < a) t = a + ((t - a) % Math.max(b - a, 1e-6) + (b - a)) % Math.max(b - a, 1e-6);
        } else if (t > this.duration) {
          t = this.duration > 0 ? t % this.duration : 0;
        }
        this.t = t;
        this._render();
      }
      this._last = now;
      requestAnimationFrame(this._tick);
    }
  }

  // positions in display space: y up
  function toDisplay(pos, up) {
    const out = new Float32Array(pos.length);
    for (let i = 0; i < pos.length; i += 3) {
      const x = pos[i], y = pos[i + 1], z = pos[i + 2];
      if (up === "z") { out[i] = x; out[i + 1] = z; out[i + 2] = -y; }
      else if (up === "x") { out[i] = -y; out[i + 1] = x; out[i + 2] = z; }
      else { out[i] = x; out[i + 1] = y; out[i + 2] = z; }
    }
    return out;
  }

  function niceStep(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    const m = x / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }

  class View {
    /**
     * container: an element to fill; poses: FMD.decodePoses(...); opts: {name, follow}
     */
    constructor(container, poses, opts = {}) {
      this.poses = poses;
      this.name = opts.name || "";
      this.follow = opts.follow !== false;
      this.container = container;
      this.canvas = FMD.el("canvas", { "aria-label": `3-D playback of ${this.name}` });
      this.caption = FMD.el("div", { class: "caption" });
      container.replaceChildren(this.canvas, this.caption);
      this.pos = toDisplay(poses.pos, poses.up_axis);
      const P = poses.p;
      this.bones = [];
      for (let i = 0; i < P; i++) if (poses.parents[i] >= 0) this.bones.push([poses.parents[i], i]);
      this.sides = poses.sides && poses.sides.length === P ? poses.sides : new Array(P).fill("");
      // extent: ground level over the whole take, height from the first frame
      let lo = Infinity, ylo = Infinity, yhi = -Infinity;
      const n = poses.n;
      for (let i = 1; i < this.pos.length; i += 3) lo = Math.min(lo, this.pos[i]);
      for (let i = 0; i < P; i++) { const y = this.pos[3 * i + 1]; ylo = Math.min(ylo, y); yhi = Math.max(yhi, y); }
      this.ground = lo;
      this.height = Math.max(yhi - ylo, 1e-6);
      let cx = 0, cz = 0;
      for (let f = 0; f < n; f++) { cx += this.pos[3 * P * f]; cz += this.pos[3 * P * f + 2]; }
      this.centre = [cx / Math.max(n, 1), this.ground + this.height / 2, cz / Math.max(n, 1)];
      this.step = niceStep(this.height / 3);
      this.reset();
      this.lastFrame = -1;
      this._bindMouse();
      this.t = 0;
    }
    reset() { this.yaw = 0.6; this.pitch = 0.28; this.dist = this.height * 2.1; }
    frameAt(t) {
      const d = this.poses.duration;
      const tt = d > 0 ? (t > d + 1e-9 ? t % (d + 1 / this.poses.fps) : t) : 0;
      return Math.max(0, Math.min(this.poses.n - 1, Math.floor(tt * this.poses.fps + 1e-6)));
    }
    _bindMouse() {
      let drag = null;
      const c = this.canvas;
      c.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); c.style.cursor = "grabbing"; });
      c.addEventListener("pointermove", (e) => {
        if (!drag) return;
        this.yaw -= (e.clientX - drag[0]) * 0.01;
        this.pitch = Math.max(-1.45, Math.min(1.45, this.pitch + (e.clientY - drag[1]) * 0.01));
        drag = [e.clientX, e.clientY];
        this.draw(this.t);
      });
      const end = () => { drag = null; c.style.cursor = "grab"; };
      c.addEventListener("pointerup", end);
      c.addEventListener("pointercancel", end);
      c.addEventListener("wheel", (e) => {
        e.preventDefault();
        this.dist = Math.max(this.height * 0.3, Math.min(this.height * 60, this.dist * Math.exp(e.deltaY * 0.0015)));
        this.draw(this.t);
      }, { passive: false });
      c.addEventListener("dblclick", () => { this.reset(); this.draw(this.t); });
    }
    _camera(target) {
      const cp = Math.cos(this.pitch), sp = Math.sin(this.pitch);
      const eye = [target[0] + this.dist * cp * Math.sin(this.yaw), target[1] + this.dist * sp, target[2] + this.dist * cp * Math.cos(this.yaw)];
      let f = [target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]];
      const fl = Math.hypot(...f); f = f.map((v) => v / fl);
      let r = [f[1] * 0 - f[2] * 1, f[2] * 0 - f[0] * 0, f[0] * 1 - f[1] * 0]; // f x up(0,1,0)
      const rl = Math.hypot(...r) || 1; r = r.map((v) => v / rl);
      const u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
      return { eye, f, r, u };
    }
    draw(t) {
      this.t = t;
      const c = this.canvas, dpr = window.devicePixelRatio || 1;
      const W = Math.max(1, Math.round(c.clientWidth * dpr)), H = Math.max(1, Math.round(c.clientHeight * dpr));
      if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
      const g = c.getContext("2d");
      g.setTransform(1, 0, 0, 1, 0, 0);
      g.clearRect(0, 0, W, H);
      const P = this.poses.p, fi = this.frameAt(t), base = 3 * P * fi, pos = this.pos;
      this.lastFrame = fi;
      const target = this.follow ? [pos[base], this.ground + this.height * 0.5, pos[base + 2]] : this.centre;
      const cam = this._camera(target);
      const F = H / (2 * Math.tan((40 * Math.PI) / 360));
      const near = this.height * 0.05;
      const project = (x, y, z) => {
        const dx = x - cam.eye[0], dy = y - cam.eye[1], dz = z - cam.eye[2];
        const zc = dx * cam.f[0] + dy * cam.f[1] + dz * cam.f[2];
        if (zc < near) return null;
        return [W / 2 + (F * (dx * cam.r[0] + dy * cam.r[1] + dz * cam.r[2])) / zc, H / 2 - (F * (dx * cam.u[0] + dy * cam.u[1] + dz * cam.u[2])) / zc, zc];
      };
      // ground grid around the target
      const s = this.step, k = 8, gx = Math.round(target[0] / s) * s, gz = Math.round(target[2] / s) * s;
      g.lineWidth = Math.max(1, dpr * 0.8);
      g.strokeStyle = "#dfe3ea";
      g.beginPath();
      for (let i = -k; i <= k; i++) {
        for (const [a, b] of [[[gx + i * s, gz - k * s], [gx + i * s, gz + k * s]], [[gx - k * s, gz + i * s], [gx + k * s, gz + i * s]]]) {
          const p = project(a[0], this.ground, a[1]), q = project(b[0], this.ground, b[1]);
          if (p && q) { g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); }
        }
      }
      g.stroke();
      // shadow on the ground
      g.strokeStyle = "rgba(40,50,70,0.13)";
      g.lineWidth = 4 * dpr;
      g.lineCap = "round";
      g.beginPath();
      for (const [a, b] of this.bones) {
        const p = project(pos[base + 3 * a], this.ground, pos[base + 3 * a + 2]);
        const q = project(pos[base + 3 * b], this.ground, pos[base + 3 * b + 2]);
        if (p && q) { g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); }
      }
      g.stroke();
      // bones, far ones first
      const segs = [];
      for (const [a, b] of this.bones) {
        const p = project(pos[base + 3 * a], pos[base + 3 * a + 1], pos[base + 3 * a + 2]);
        const q = project(pos[base + 3 * b], pos[base + 3 * b + 1], pos[base + 3 * b + 2]);
        if (p && q) segs.push([p, q, this.sides[b]]);
      }
      segs.sort((x, y) => (y[0][2] + y[1][2]) - (x[0][2] + x[1][2]));
      const w = Math.max(2, (F * this.height * 0.022) / this.dist) * 1;
      for (const [p, q, side] of segs) {
        g.strokeStyle = COLOURS[side] || COLOURS[""];
        g.lineWidth = w;
        g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke();
      }
      g.fillStyle = "#1d2330";
      for (let i = 0; i < this.poses.n_joints; i++) {
        const p = project(pos[base + 3 * i], pos[base + 3 * i + 1], pos[base + 3 * i + 2]);
        if (p) { g.beginPath(); g.arc(p[0], p[1], w * 0.55, 0, 2 * Math.PI); g.fill(); }
      }
      const skipped = this.poses.skipped_frames && fi < this.poses.skipped_frames ? " (bind pose, not profiled)" : "";
      this.caption.replaceChildren(FMD.el("b", {}, this.name), `  frame ${fi + 1} / ${this.poses.n}${skipped}`);
    }
  }

  return { Clock, View };
})();
