// INTENT Studio's browser player (a Streamlit v2 component; see ui/player.py for the data).
//
// The page sends a stretch of frames; this plays it on a canvas at the browser's frame rate
// (positions interpolated between recording frames while playing), answers hover and click at
// once, handles the keys itself, and reports to the page only when something happens: play,
// pause, step, seek (with the exact frame shown), a click, or a stretch about to run out.

const PREFETCH_S = 3.0;        // ask for the next stretch when this much (at the speed) is left, at least
const PREFETCH_MARGIN = 2.0;   // ... or this many times the last round trip for a stretch, when that is longer
const MAX_PREFETCH_SHARE = 0.8; // ... but never before this share of the stretch ahead has been played
const STEP_REPORT_MS = 150;    // steps in quick succession are reported once
const RING_PX = 14;

function clamp(value, low, high) { return Math.min(Math.max(value, low), high); }

function formatTime(frame, rate) {
  const seconds = frame / rate;
  const minutes = Math.floor(seconds / 60);
  return `${minutes}:${(seconds - 60 * minutes).toFixed(2).padStart(5, "0")}`;
}

// Where each id label goes, without two overlapping: label i (in priority order) tries above its
// agent, then below, right and left of it; the first spot clear of every label placed before it
// wins, and a label with no clear spot is left out (hover and click still name that agent).
// anchors: [[u, v], ...] (px), widths: [px, ...]; returns [[x, y] centres or null, ...].
function placeLabels(anchors, widths, height, offset) {
  const placed = [], result = [];
  for (let i = 0; i < anchors.length; i++) {
    const [u, v] = anchors[i], w = widths[i] + 2, h = height + 2;
    const spots = [[u, v - offset], [u, v + offset], [u + offset + w / 2, v], [u - offset - w / 2, v]];
    const free = spots.find(([x, y]) => placed.every((box) =>
      Math.abs(box[0] - x) * 2 >= box[2] + w || Math.abs(box[1] - y) * 2 >= box[3] + h));
    if (free) { placed.push([free[0], free[1], w, h]); }
    result.push(free || null);
  }
  return result;
}

// The stretch's per-row columns arrive as one Arrow table (ui/player.py's ROW_COLUMNS, the same
// names); each becomes a typed array, which the drawing code indexes like the JSON lists it replaced.
const ROW_COLUMNS = ["track", "x", "y", "heading", "length", "width", "speed", "type", "road", "excluded", "turn", "confidence"];

function unpackStretch(window, rows) {
  const stretch = Object.assign({}, window);
  const readable = rows && typeof rows.getChild === "function";
  for (const name of ROW_COLUMNS) {
    const column = readable ? rows.getChild(name) : null;
    stretch[name] = column ? column.toArray() : new Float32Array(0);
  }
  if (!readable) { stretch.offsets = (window.offsets || [0]).map(() => 0); }  // unreadable rows: an empty stretch
  return stretch;
}

// Index of the last element of the ascending array <= value (-1 when none).
function floorIndex(array, value) {
  let low = 0, high = array.length - 1, found = -1;
  while (low <= high) {
    const middle = (low + high) >> 1;
    if (array[middle] <= value) { found = middle; low = middle + 1; } else { high = middle - 1; }
  }
  return found;
}

class Player {
  constructor(root) {
    this.root = root;
    this.el = (name) => root.querySelector(`[data-player="${name}"]`);
    this.canvas = this.el("map");
    this.strip = this.el("strip");
    this.stage = this.el("stage");
    this.tip = this.el("tip");
    this.status = this.el("status");
    this.scrubber = this.el("scrubber");
    this.playButton = root.querySelector('[data-player-action="play"]');
    this.state = { frame: 0, playing: false, speed: 1, anchorFrame: 0, anchorTime: 0, seq: 0 };
    this.appliedToken = null;
    this.pendingClick = null;
    this.selected = null;
    this.hover = null;
    this.refillAsked = null;
    this.refillAskedAt = null;
    this.roundTripS = 0;
    this.stepTimer = null;
    this.background = null;
    this.backgroundKey = null;
    this.draws = 0;
    this.shownReported = false;
    this.lastDrawKey = null;
    this.alive = true;
    this.bind();
    this.observer = new ResizeObserver(() => this.layout());
    this.observer.observe(root);
    this.tick = this.tick.bind(this);
    requestAnimationFrame(this.tick);
  }

  // ---- data from the page ---------------------------------------------------------------------
  update(data, setStateValue, setTriggerValue) {
    this.setStateValue = setStateValue;
    this.setTriggerValue = setTriggerValue;
    const firstData = !this.data || this.data.id !== data.id;
    this.data = data;
    this.window = unpackStretch(data.window, data.rows);
    if (this.refillAskedAt !== null) {
      // How long the page took for the stretch asked for: the next one is asked that much earlier.
      this.roundTripS = (performance.now() - this.refillAskedAt) / 1000;
      this.refillAskedAt = null;
    }
    this.refillAsked = null;
    this.stretchFrom = this.state.frame;  // where the player was when this stretch came
    if (data.backgroundKey !== this.backgroundKey) {
      this.backgroundKey = data.backgroundKey;
      this.background = null;
      this.backgroundLayer = null;
      if (data.background) {
        const image = new Image();
        image.onload = () => { this.background = image; this.backgroundLayer = null; this.lastDrawKey = null; };
        image.src = data.background;
      }
    }
    if (firstData || data.start.token !== this.appliedToken) {
      this.appliedToken = data.start.token;
      this.state.speed = data.start.speed;
      this.setFrame(data.start.frame);
      this.state.playing = Boolean(data.start.playing);
      this.anchor();
    }
    if (this.pendingClick === null || data.selected === this.pendingClick) {
      this.pendingClick = null;
      this.selected = data.selected;
    }
    this.buildSpeeds();
    this.strip.hidden = data.showStrip === false;  // Review has no intention timeline to show
    const [low, high] = this.range();
    this.scrubber.min = String(low);
    this.scrubber.max = String(high);
    this.layout();
    this.lastDrawKey = null;
  }

  range() {
    const loop = this.data.loop;
    return loop ? [loop[0], loop[1]] : [0, Math.max(this.data.numFrames - 1, 0)];
  }

  buildSpeeds() {
    const box = this.el("speeds");
    const wanted = this.data.speeds.join(",");
    if (box.dataset.speeds !== wanted) {
      box.dataset.speeds = wanted;
      box.replaceChildren(...this.data.speeds.map((speed) => {
        const button = document.createElement("button");
        button.type = "button";
        button.dataset.playerAction = "speed";
        button.dataset.speed = String(speed);
        button.textContent = `×${speed}`;
        return button;
      }));
    }
    for (const button of box.children) {
      button.classList.toggle("intent-player-active", Number(button.dataset.speed) === this.state.speed);
    }
  }

  // ---- size -----------------------------------------------------------------------------------
  layout() {
    if (!this.data) { return; }
    const [x0, x1, y0, y1] = this.data.extent;
    const aspect = (y1 - y0) / Math.max(x1 - x0, 1e-9);
    const available = this.root.clientWidth || 800;
    // The map ends above the bottom of the window (1366x768 and up), the controls above it in
    // view: it is as tall as the room left below its top, at most maxHeightShare of the window.
    const top = this.stage.getBoundingClientRect().top + window.scrollY;
    this.stageTop = top;
    const room = window.innerHeight - top - 36;
    const maxHeight = Math.max(240, Math.min(room, window.innerHeight * this.data.maxHeightShare));
    const width = Math.min(available, maxHeight / aspect);
    const height = width * aspect;
    const ratio = window.devicePixelRatio || 1;
    this.stage.style.width = `${width}px`;
    this.stage.style.height = `${height}px`;
    if (this.canvas.width !== Math.round(width * ratio) || this.canvas.height !== Math.round(height * ratio)) {
      this.canvas.width = Math.round(width * ratio);
      this.canvas.height = Math.round(height * ratio);
    }
    const stripWidth = this.strip.clientWidth || available;
    if (this.strip.width !== Math.round(stripWidth * ratio)) {
      this.strip.width = Math.round(stripWidth * ratio);
      this.strip.height = Math.round(96 * ratio);
    }
    this.scale = (width * ratio) / (x1 - x0);
    this.ratio = ratio;
    this.lastDrawKey = null;
  }

  toPx(x, y) {
    const [x0, , , y1] = this.data.extent;
    return [(x - x0) * this.scale, (y1 - y) * this.scale];
  }

  // ---- transport ------------------------------------------------------------------------------
  anchor() {
    this.state.anchorFrame = this.state.frame;
    this.state.anchorTime = performance.now();
  }

  setFrame(frame) {
    const [low, high] = this.range();
    this.state.frame = clamp(Math.round(frame), low, high);
  }

  // The frame on screen: an integer frame of the stretch (while playing, the last one passed).
  shownFrame() {
    const frames = this.window.frames;
    const index = floorIndex(frames, this.state.frame);
    return index >= 0 ? frames[index] : Math.round(this.state.frame);
  }

  report(reason) {
    if (!this.setStateValue) { return; }
    this.state.seq += 1;
    this.setStateValue("position", {
      // Paused, the frame asked for (it may not be loaded yet); playing, the frame passed last.
      frame: Math.floor(this.state.frame),
      playing: this.state.playing, speed: this.state.speed, seq: this.state.seq, reason,
    });
  }

  togglePlay() {
    const [low, high] = this.range();
    if (this.state.playing) {
      this.state.playing = false;
      this.state.frame = this.shownFrame();
    } else {
      if (!this.data.loop && this.state.frame >= high) { this.state.frame = low; }
      this.state.playing = true;
    }
    this.anchor();
    this.report(this.state.playing ? "play" : "pause");
    this.lastDrawKey = null;
  }

  step(frames) {
    this.state.playing = false;
    this.setFrame(this.shownFrame() + frames);
    this.anchor();
    this.lastDrawKey = null;
    clearTimeout(this.stepTimer);
    this.stepTimer = setTimeout(() => this.report("step"), STEP_REPORT_MS);
  }

  seek(frame, final) {
    this.setFrame(frame);
    this.anchor();
    this.lastDrawKey = null;
    if (final) { this.report("seek"); }
  }

  setSpeed(speed) {
    this.state.frame = this.state.playing ? this.state.frame : this.shownFrame();
    this.state.speed = speed;
    this.anchor();
    this.buildSpeeds();
    this.report("speed");
  }

  bind() {
    this.root.addEventListener("click", (event) => {
      const button = event.target.closest("[data-player-action]");
      if (!button) { return; }
      const action = button.dataset.playerAction;
      if (action === "play") { this.togglePlay(); }
      else if (action === "back25") { this.step(-25); }
      else if (action === "back1") { this.step(-1); }
      else if (action === "fwd1") { this.step(1); }
      else if (action === "fwd25") { this.step(25); }
      else if (action === "speed") { this.setSpeed(Number(button.dataset.speed)); }
    });
    this.scrubber.addEventListener("input", () => { this.state.playing = false; this.seek(Number(this.scrubber.value), false); });
    this.scrubber.addEventListener("change", () => this.seek(Number(this.scrubber.value), true));
    this.canvas.addEventListener("mousemove", (event) => this.onHover(event));
    this.canvas.addEventListener("mouseleave", () => { this.hover = null; this.tip.hidden = true; this.lastDrawKey = null; });
    this.canvas.addEventListener("click", (event) => this.onClick(event));
    this.onKey = (event) => {
      if (!this.data || !this.root.isConnected) { return; }
      const target = event.target;
      const typing = target && (["INPUT", "TEXTAREA", "SELECT"].includes(target.tagName) || target.isContentEditable);
      if (typing && target !== this.scrubber) { return; }
      const arrows = this.data.keys === "playback";
      if (event.code === "Space") { event.preventDefault(); this.togglePlay(); }
      else if (arrows && event.key === "ArrowLeft") { event.preventDefault(); this.step(event.shiftKey ? -25 : -1); }
      else if (arrows && event.key === "ArrowRight") { event.preventDefault(); this.step(event.shiftKey ? 25 : 1); }
    };
    document.addEventListener("keydown", this.onKey, true);
  }

  destroy() {
    this.alive = false;
    document.removeEventListener("keydown", this.onKey, true);
    this.observer.disconnect();
  }

  // ---- hit testing ----------------------------------------------------------------------------
  agentAt(event) {
    const box = this.canvas.getBoundingClientRect();
    const u = (event.clientX - box.left) * this.ratio, v = (event.clientY - box.top) * this.ratio;
    const [x0, , , y1] = this.data.extent;
    const x = u / this.scale + x0, y = y1 - v / this.scale;
    const w = this.window;
    const index = floorIndex(w.frames, this.state.frame);
    if (index < 0) { return null; }
    let best = null, bestDistance = Infinity;
    for (let row = w.offsets[index]; row < w.offsets[index + 1]; row++) {
      const dx = x - w.x[row], dy = y - w.y[row];
      const heading = (w.heading[row] * Math.PI) / 180;
      const along = dx * Math.cos(heading) + dy * Math.sin(heading);
      const across = -dx * Math.sin(heading) + dy * Math.cos(heading);
      const halfLength = Math.max(w.length[row], 1.5) / 2 + 0.8, halfWidth = Math.max(w.width[row], 1.5) / 2 + 0.8;
      const distance = Math.hypot(dx, dy);
      if (Math.abs(along) <= halfLength && Math.abs(across) <= halfWidth && distance < bestDistance) { best = row; bestDistance = distance; }
    }
    return best;
  }

  onHover(event) {
    const row = this.agentAt(event);
    const track = row === null ? null : this.window.track[row];
    if (track !== this.hover) { this.hover = track; this.lastDrawKey = null; }
    if (row === null) { this.tip.hidden = true; return; }
    const w = this.window, style = this.data.style;
    const prediction = w.turn[row] >= 0 ? ` · ${style.maneuvers[w.turn[row]]} ${(w.confidence[row] * 100).toFixed(0)}%` : "";
    this.tip.textContent = `track ${track} · ${w.types[w.type[row]]} · ${w.speed[row].toFixed(1)} m/s · ${w.roads[w.road[row]]}${prediction}${w.excluded[row] ? " · excluded" : ""}`;
    const box = this.stage.getBoundingClientRect();
    this.tip.style.left = `${event.clientX - box.left}px`;
    this.tip.style.top = `${event.clientY - box.top}px`;
    this.tip.hidden = false;
  }

  onClick(event) {
    const row = this.agentAt(event);
    if (row === null) { return; }
    const track = this.window.track[row];
    this.selected = track;
    this.pendingClick = track;
    this.lastDrawKey = null;
    this.draw();  // ringed at once, before the page has heard of it
    if (this.setTriggerValue) { this.setTriggerValue("click", { track, frame: this.shownFrame() }); }
  }

  // ---- the animation loop ---------------------------------------------------------------------
  tick(now) {
    if (!this.alive) { return; }
    requestAnimationFrame(this.tick);
    if (!this.root.isConnected) { this.destroy(); return; }
    if (!this.data) { return; }
    if (now - (this.lastLayoutCheck || 0) > 500) {  // content above may have grown or shrunk
      this.lastLayoutCheck = now;
      if (Math.abs(this.stage.getBoundingClientRect().top + window.scrollY - this.stageTop) > 1) { this.layout(); }
    }
    const state = this.state, rate = this.data.frameRate;
    const [low, high] = this.range();
    let buffering = false;
    if (state.playing) {
      let frame = state.anchorFrame + ((now - state.anchorTime) / 1000) * rate * state.speed;
      if (this.data.loop) {
        frame = low + ((frame - low) % (high - low + 1));
      } else if (frame >= high) {
        frame = high;
        state.playing = false;
        state.frame = high;
        this.anchor();
        this.report("end");
      }
      const frames = this.window.frames;
      const lastLoaded = frames[frames.length - 1];
      if (!this.data.loop && frame > lastLoaded && lastLoaded < high) {
        frame = lastLoaded;  // the next stretch is late: hold, then go on from here
        state.anchorFrame = lastLoaded;
        state.anchorTime = now;
        buffering = true;
      }
      if (state.playing) { state.frame = frame; }
      const left = (lastLoaded - frame) / (rate * state.speed);
      // A busy machine answers slowly: ask early enough for the answer to come before the end.
      const span = (lastLoaded - (this.stretchFrom ?? frame)) / (rate * state.speed);
      const lead = Math.min(Math.max(PREFETCH_S, PREFETCH_MARGIN * this.roundTripS), Math.max(PREFETCH_S, MAX_PREFETCH_SHARE * span));
      if (!this.data.loop && left < lead && lastLoaded < high && this.refillAsked !== lastLoaded) {
        this.refillAsked = lastLoaded;
        this.refillAskedAt = performance.now();
        this.report("refill");
      }
    } else if (!this.data.loop) {
      const frames = this.window.frames;
      if (floorIndex(frames, state.frame) < 0 || frames[floorIndex(frames, state.frame)] !== state.frame) { buffering = true; }
    }
    const key = `${state.frame.toFixed(3)}|${this.selected}|${this.hover}|${this.window.frames[0]}|${this.backgroundKey}|${this.background !== null}`;
    if (key !== this.lastDrawKey) {
      this.lastDrawKey = key;
      this.draw();
      this.drawStrip();
      this.draws += 1;
      this.root.dataset.draws = String(this.draws);
      // The page holds back work that would compete with the first map (the model's load) until
      // the map is on screen: say so once.
      if (this.data.reportShown && !this.shownReported) {
        this.shownReported = true;
        this.report("shown");
      }
    }
    const shown = this.shownFrame();
    const agents = this.agentCount;
    const text = `frame ${shown} / ${this.data.numFrames - 1} · ${formatTime(shown, rate)} · ${agents} agents · ${state.playing ? "playing" : "paused"} ×${state.speed}${buffering ? " · loading frames…" : ""}`;
    if (this.status.textContent !== text) { this.status.textContent = text; }
    this.root.dataset.frame = String(shown);
    this.root.dataset.playing = String(state.playing);
    this.root.dataset.selected = this.selected === null || this.selected === undefined ? "" : String(this.selected);
    const label = state.playing ? "Pause" : "Play";
    if (this.playButton.textContent !== label) { this.playButton.textContent = label; }
    if (document.activeElement !== this.scrubber || state.playing) { this.scrubber.value = String(shown); }
  }

  // Rows of the stretch's frame index, with positions moved towards the next frame by t (0..1).
  rowsAt(index, t) {
    const w = this.window;
    const start = w.offsets[index], stop = w.offsets[index + 1];
    const x = w.x.slice(start, stop), y = w.y.slice(start, stop), heading = w.heading.slice(start, stop);
    if (t > 0 && index + 1 < w.frames.length) {
      let other = w.offsets[index + 1];
      const otherStop = w.offsets[index + 2];
      for (let row = start; row < stop; row++) {  // both frames are sorted by track id: one merge
        while (other < otherStop && w.track[other] < w.track[row]) { other++; }
        if (other < otherStop && w.track[other] === w.track[row]) {
          const i = row - start;
          x[i] += (w.x[other] - w.x[row]) * t;
          y[i] += (w.y[other] - w.y[row]) * t;
          let turn = ((w.heading[other] - w.heading[row] + 540) % 360) - 180;
          heading[i] += turn * t;
        }
      }
    }
    return { start, stop, x, y, heading };
  }

  draw() {
    const ctx = this.canvas.getContext("2d");
    const w = this.window, style = this.data.style, ratio = this.ratio;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.backgroundAtSize(), 0, 0);
    const index = floorIndex(w.frames, this.state.frame);
    this.agentCount = 0;
    if (index < 0) { return; }
    const next = index + 1 < w.frames.length ? w.frames[index + 1] : w.frames[index];
    const t = this.state.playing && next > w.frames[index] ? clamp((this.state.frame - w.frames[index]) / (next - w.frames[index]), 0, 1) : 0;
    const rows = this.rowsAt(index, t);
    this.agentCount = rows.stop - rows.start;

    // Trails: each shown agent's positions over the last trailFrames frames of the stretch.
    const trailFrames = this.data.trailFrames;
    if (trailFrames > 0) {
      const shownTracks = new Set(w.track.slice(rows.start, rows.stop));
      const paths = new Map();
      for (let j = index; j >= 0 && w.frames[j] >= w.frames[index] - trailFrames; j--) {
        for (let row = w.offsets[j]; row < w.offsets[j + 1]; row++) {
          const track = w.track[row];
          if (!shownTracks.has(track)) { continue; }
          if (!paths.has(track)) { paths.set(track, []); }
          paths.get(track).push(row);
        }
      }
      ctx.strokeStyle = "rgba(255,255,255,0.6)";
      ctx.lineWidth = 1.5 * ratio;
      ctx.beginPath();
      for (const trail of paths.values()) {
        if (trail.length < 2) { continue; }
        trail.forEach((row, k) => { const [u, v] = this.toPx(w.x[row], w.y[row]); if (k === 0) { ctx.moveTo(u, v); } else { ctx.lineTo(u, v); } });
      }
      ctx.stroke();
    }

    // Boxes and pedestrians/cyclists.
    ctx.lineWidth = 1 * ratio;
    ctx.strokeStyle = "#111111";
    for (let i = 0; i < this.agentCount; i++) {
      const row = rows.start + i;
      const type = w.types[w.type[row]];
      ctx.fillStyle = style.agentColours[type] || style.otherColour;
      const [u, v] = this.toPx(rows.x[i], rows.y[i]);
      if (w.length[row] <= 0 || w.width[row] <= 0) {
        ctx.beginPath();
        ctx.arc(u, v, 4 * ratio, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
        continue;
      }
      const heading = (rows.heading[i] * Math.PI) / 180;
      ctx.save();
      ctx.translate(u, v);
      ctx.rotate(-heading);
      const length = Math.max(w.length[row], 0.5) * this.scale, width = Math.max(w.width[row], 0.5) * this.scale;
      ctx.beginPath();
      ctx.rect(-length / 2, -width / 2, length, width);
      ctx.globalAlpha = w.excluded[row] ? 0.55 : 1;
      ctx.fill();
      ctx.globalAlpha = 1;
      ctx.stroke();
      ctx.restore();
    }

    // Intention arrows: turned by the predicted maneuver, longer when surer.
    ctx.lineWidth = 3.5 * ratio;
    ctx.lineCap = "round";
    for (let i = 0; i < this.agentCount; i++) {
      const row = rows.start + i;
      const turn = w.turn[row];
      if (turn < 0) { continue; }
      const heading = (rows.heading[i] * Math.PI) / 180;
      const front = Math.max(w.length[row], 1) / 2;
      const startX = rows.x[i] + front * Math.cos(heading), startY = rows.y[i] + front * Math.sin(heading);
      const direction = heading + (style.turnDeg[turn] * Math.PI) / 180;
      const length = style.arrowMinM + style.arrowPerConfidenceM * w.confidence[row];
      const [u0, v0] = this.toPx(startX, startY);
      const [u1, v1] = this.toPx(startX + length * Math.cos(direction), startY + length * Math.sin(direction));
      ctx.strokeStyle = style.intentionColours[turn];
      ctx.beginPath();
      ctx.moveTo(u0, v0);
      ctx.lineTo(u1, v1);
      ctx.stroke();
    }

    // The selected and the hovered agent, then the ids on top of everything.
    for (let i = 0; i < this.agentCount; i++) {
      const row = rows.start + i, track = w.track[row];
      if (track !== this.selected && track !== this.hover) { continue; }
      const [u, v] = this.toPx(rows.x[i], rows.y[i]);
      ctx.strokeStyle = track === this.selected ? "#ffffff" : "rgba(255,255,255,0.55)";
      ctx.lineWidth = (track === this.selected ? 3 : 2) * ratio;
      ctx.beginPath();
      ctx.arc(u, v, RING_PX * ratio, 0, 2 * Math.PI);
      ctx.stroke();
    }
    this.labels = [];
    if (this.data.showIds) {
      ctx.font = `${12 * ratio}px sans-serif`;
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.lineWidth = 3 * ratio;
      ctx.strokeStyle = "rgba(30,30,30,0.9)";
      ctx.fillStyle = "#ffffff";
      // The selected and the hovered agent's ids first: they always find a spot.
      const order = [...Array(this.agentCount).keys()].sort((a, b) => {
        const rank = (i) => (w.track[rows.start + i] === this.selected ? 0 : w.track[rows.start + i] === this.hover ? 1 : 2);
        return rank(a) - rank(b) || a - b;
      });
      const texts = order.map((i) => String(w.track[rows.start + i]));
      const spots = placeLabels(
        order.map((i) => this.toPx(rows.x[i], rows.y[i])), texts.map((text) => ctx.measureText(text).width), 12 * ratio, 14 * ratio,
      );
      spots.forEach((spot, k) => {
        if (spot === null) { return; }
        ctx.strokeText(texts[k], spot[0], spot[1]);
        ctx.fillText(texts[k], spot[0], spot[1]);
        this.labels.push({ track: Number(texts[k]), x: spot[0], y: spot[1], width: ctx.measureText(texts[k]).width, height: 12 * ratio });
      });
    }
  }

  // The background scaled to the canvas once per size: scaling the photo on every animation
  // frame is most of a frame's drawing time without a GPU.
  backgroundAtSize() {
    const { width, height } = this.canvas;
    if (!this.backgroundLayer || this.backgroundLayer.width !== width || this.backgroundLayer.height !== height) {
      const layer = document.createElement("canvas");
      layer.width = width;
      layer.height = height;
      const ctx = layer.getContext("2d");
      ctx.fillStyle = "#5f7452";
      ctx.fillRect(0, 0, width, height);
      if (this.background) { ctx.drawImage(this.background, 0, 0, width, height); }
      this.backgroundLayer = layer;
    }
    return this.backgroundLayer;
  }

  // The selected track's intention probabilities under the map, with the event and now marked.
  drawStrip() {
    const ctx = this.strip.getContext("2d");
    const ratio = this.ratio, width = this.strip.width, height = this.strip.height;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, width, height);
    ctx.font = `${12 * ratio}px sans-serif`;
    ctx.textBaseline = "top";
    ctx.fillStyle = "rgba(49,51,63,0.75)";
    const timeline = this.data.timeline;
    if (this.selected === null || this.selected === undefined) {
      ctx.fillText("Click a vehicle (also while playing) to see its intention timeline here.", 4 * ratio, 4 * ratio);
      this.root.dataset.strip = "";
      return;
    }
    if (!timeline || timeline.track !== this.selected) {
      ctx.fillText(`track ${this.selected}: loading its timeline…`, 4 * ratio, 4 * ratio);
      this.root.dataset.strip = "";
      return;
    }
    if (!timeline.frames.length) {
      ctx.fillText(`track ${this.selected}: no intention timeline (no model, or the track is excluded from prediction)`, 4 * ratio, 4 * ratio);
      this.root.dataset.strip = String(this.selected);
      return;
    }
    const frames = timeline.frames, first = frames[0], last = frames[frames.length - 1];
    const top = 20 * ratio, bottom = height - 4 * ratio, left = 4 * ratio, right = width - 4 * ratio;
    const xOf = (frame) => left + ((frame - first) / Math.max(last - first, 1)) * (right - left);
    const yOf = (p) => bottom - p * (bottom - top);
    if (timeline.event !== null && timeline.event <= last) {
      ctx.fillStyle = "rgba(120,120,130,0.18)";  // after the event: not what the model predicts
      ctx.fillRect(xOf(Math.max(timeline.event, first)), top, right - xOf(Math.max(timeline.event, first)), bottom - top);
      ctx.fillStyle = "#d00000";
      ctx.fillRect(xOf(timeline.event) - ratio, top, 2 * ratio, bottom - top);
    }
    if (timeline.lastCounted !== null && timeline.lastCounted >= first) {
      ctx.strokeStyle = "#444";
      ctx.setLineDash([4 * ratio, 3 * ratio]);
      ctx.lineWidth = ratio;
      ctx.beginPath();
      ctx.moveTo(xOf(timeline.lastCounted), top);
      ctx.lineTo(xOf(timeline.lastCounted), bottom);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    const style = this.data.style;
    ctx.lineWidth = 2 * ratio;
    timeline.p.forEach((values, k) => {
      ctx.strokeStyle = style.intentionColours[k];
      ctx.beginPath();
      values.forEach((p, i) => { if (i === 0) { ctx.moveTo(xOf(frames[i]), yOf(p)); } else { ctx.lineTo(xOf(frames[i]), yOf(p)); } });
      ctx.stroke();
    });
    const now = clamp(this.state.frame, first, last);
    ctx.fillStyle = "#111";
    ctx.fillRect(xOf(now) - ratio / 2, top, ratio, bottom - top);
    const at = Math.max(floorIndex(frames, now), 0);
    const values = timeline.p.map((series, k) => `${style.maneuvers[k]} ${(series[at] * 100).toFixed(0)}%`).join(" · ");
    ctx.fillStyle = "rgba(49,51,63,0.85)";
    const truth = timeline.truth ? ` · labelled ${timeline.truth}` : "";
    ctx.fillText(`track ${timeline.track}: ${values}${truth} · red: event · dashed: last window that counts`, left, 3 * ratio);
    this.root.dataset.strip = String(timeline.track);
  }
}

Player.placeLabels = placeLabels;  // for the browser tests

export default function (component) {
  const { data, parentElement, setStateValue, setTriggerValue } = component;
  const root = parentElement.querySelector('[data-player="root"]');
  if (!root.__player) { root.__player = new Player(root); }
  root.__player.update(data, setStateValue, setTriggerValue);
  return () => {
    if (root.__player && !root.isConnected) { root.__player.destroy(); root.__player = null; }
  };
}
