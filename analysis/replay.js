// swarm-des browser replay: draws a run's snapshots, links and messages on one canvas.
// The data is the JSON in #replay-data (written by analysis/replay.py); nothing is fetched.
(() => {
  "use strict";
  const D = JSON.parse(document.getElementById("replay-data").textContent);

  function decode(text, Type) {
    const bin = atob(text);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }

  const N = D.robots;
  const times = Float64Array.from(D.times);
  const S = times.length;
  const pos = decode(D.pos, Float64Array); // S * N * 2
  const col = decode(D.colour, Uint16Array); // S * N, index into D.colours
  const stateOf = decode(D.state, Uint16Array); // S * N, index into D.state_labels
  const stageOf = decode(D.stage, Uint16Array); // S * N, index into D.stage_names
  const link = {
    t: decode(D.links.t, Float64Array),
    u: decode(D.links.u, Int32Array),
    v: decode(D.links.v, Int32Array),
    c: decode(D.links.c, Int8Array),
  };
  const msg = D.messages && {
    sent: decode(D.messages.sent, Float64Array),
    done: decode(D.messages.done, Float64Array),
    from: decode(D.messages.from, Int32Array),
    to: decode(D.messages.to, Int32Array),
    kind: decode(D.messages.kind, Uint16Array),
    outcome: decode(D.messages.outcome, Uint8Array),
    kinds: D.messages.kinds,
    outcomes: D.messages.outcomes,
    longest: D.messages.longest,
  };

  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d", { alpha: false });
  const slider = document.getElementById("time");
  const clock = document.getElementById("clock");
  const playButton = document.getElementById("play");
  const speedBox = document.getElementById("speed");
  const showLinks = document.getElementById("show-links");
  const showMessages = document.getElementById("show-messages");
  const details = document.getElementById("details");
  const t0 = times[0];
  const t1 = times[S - 1];

  let now = t0;
  let playing = false;
  let looping = false; // wrap around at the end instead of stopping (fps measurement)
  let selected = -1;
  let framesDrawn = 0;
  const drawn = new Float64Array(N * 2); // data coordinates of the last frame
  const pixels = new Float64Array(N * 2); // and their canvas pixels (CSS px)
  let view = { scale: 1, ox: 0, oy: 0, radius: 4, width: 0, height: 0 };

  // -- time -------------------------------------------------------------------------------
  function indexAt(t) {
    let lo = 0;
    let hi = S - 1;
    if (t <= times[0]) return 0;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (times[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }

  // The link graph at t: the log replayed from the start, or on from the last time asked.
  let linkCursor = 0;
  let linkTime = -Infinity;
  const linkSet = new Map();
  function linksAt(t) {
    if (t < linkTime) {
      linkCursor = 0;
      linkSet.clear();
    }
    while (linkCursor < link.t.length && link.t[linkCursor] <= t) {
      const key = link.u[linkCursor] * N + link.v[linkCursor];
      if (link.c[linkCursor] > 0) linkSet.set(key, [link.u[linkCursor], link.v[linkCursor]]);
      else linkSet.delete(key);
      linkCursor++;
    }
    linkTime = t;
    return linkSet;
  }

  // -- layout -----------------------------------------------------------------------------
  function resize() {
    const box = canvas.parentElement.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(200, box.width);
    const h = Math.max(200, box.height);
    canvas.style.width = w + "px";
    canvas.style.height = h + "px";
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const [aw, ah] = D.arena;
    const pad = 14;
    const scale = Math.min((w - 2 * pad) / aw, (h - 2 * pad) / ah);
    const spacing = Math.sqrt((aw * ah) / Math.max(N, 1));
    view = {
      scale,
      ox: (w - scale * aw) / 2,
      oy: (h + scale * ah) / 2,
      radius: Math.min(7, Math.max(1.5, 0.18 * spacing * scale)),
      width: w,
      height: h,
    };
    draw();
  }

  const px = (x) => view.ox + x * view.scale;
  const py = (y) => view.oy - y * view.scale;

  // -- drawing ----------------------------------------------------------------------------
  function draw() {
    const t = now;
    const k = indexAt(t);
    const k2 = Math.min(k + 1, S - 1);
    const w = k2 > k && t > times[k] ? (t - times[k]) / (times[k2] - times[k]) : 0;
    const a = k * N * 2;
    const b = k2 * N * 2;
    for (let i = 0; i < N * 2; i++) {
      const v = w > 0 ? pos[a + i] + (pos[b + i] - pos[a + i]) * w : pos[a + i];
      drawn[i] = v;
    }
    for (let i = 0; i < N; i++) {
      pixels[2 * i] = px(drawn[2 * i]);
      pixels[2 * i + 1] = py(drawn[2 * i + 1]);
    }
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, view.width, view.height);
    ctx.strokeStyle = "#d0d0d0";
    ctx.lineWidth = 1;
    ctx.strokeRect(px(0), py(D.arena[1]), D.arena[0] * view.scale, D.arena[1] * view.scale);

    const links = linksAt(t);
    if (showLinks.checked && links.size) {
      ctx.beginPath();
      for (const [u, v] of links.values()) {
        ctx.moveTo(pixels[2 * u], pixels[2 * u + 1]);
        ctx.lineTo(pixels[2 * v], pixels[2 * v + 1]);
      }
      ctx.strokeStyle = "#7a7a7a";
      ctx.lineWidth = 1.6;
      ctx.stroke();
    }
    if (msg && showMessages.checked) drawMessages(t);

    // one path per colour: a thousand robots cost a handful of fill calls
    const r = view.radius;
    const buckets = new Map();
    const c0 = k * N;
    for (let i = 0; i < N; i++) {
      const c = col[c0 + i];
      let list = buckets.get(c);
      if (!list) buckets.set(c, (list = []));
      list.push(i);
    }
    ctx.lineWidth = r > 3 ? 1 : 0.5;
    ctx.strokeStyle = "#282828";
    for (const [c, list] of buckets) {
      ctx.beginPath();
      for (const i of list) {
        ctx.moveTo(pixels[2 * i] + r, pixels[2 * i + 1]);
        ctx.arc(pixels[2 * i], pixels[2 * i + 1], r, 0, 2 * Math.PI);
      }
      ctx.fillStyle = D.colours[c];
      ctx.fill();
      if (r > 2) ctx.stroke();
    }
    if (selected >= 0) {
      ctx.beginPath();
      ctx.arc(pixels[2 * selected], pixels[2 * selected + 1], r + 4, 0, 2 * Math.PI);
      ctx.strokeStyle = "#000000";
      ctx.lineWidth = 2;
      ctx.stroke();
    }
    clock.textContent = `t = ${t.toFixed(1)} s  ·  ${stageCaption(k)}${noteCaption(t)}`;
    if (!dragging) slider.value = String(t);
    showLegend(k);
    if (selected >= 0) showDetails(k, t);
    framesDrawn++;
  }

  function drawMessages(t) {
    // messages in flight: sent at or before t, resolved after; found from the sorted send
    // times, looking back no further than the longest flight
    let lo = 0;
    let hi = msg.sent.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (msg.sent[mid] <= t) lo = mid + 1;
      else hi = mid;
    }
    ctx.fillStyle = "rgba(220, 30, 30, 0.8)";
    ctx.beginPath();
    let shown = 0;
    for (let j = lo - 1; j >= 0 && msg.sent[j] >= t - msg.longest && shown < 4000; j--) {
      if (msg.done[j] <= t) continue;
      const f = (t - msg.sent[j]) / Math.max(msg.done[j] - msg.sent[j], 1e-9);
      const s = msg.from[j];
      const d = msg.to[j];
      const x = pixels[2 * s] + (pixels[2 * d] - pixels[2 * s]) * f;
      const y = pixels[2 * s + 1] + (pixels[2 * d + 1] - pixels[2 * s + 1]) * f;
      ctx.moveTo(x + 2, y);
      ctx.arc(x, y, 2, 0, 2 * Math.PI);
      shown++;
    }
    ctx.fill();
  }

  function stageCaption(k) {
    const counts = new Map();
    for (let i = 0; i < N; i++) {
      const s = stageOf[k * N + i];
      counts.set(s, (counts.get(s) || 0) + 1);
    }
    const order = [...counts.entries()].sort((x, y) => y[1] - x[1] || x[0] - y[0]);
    const name = (s) => D.stage_names[s] || "run";
    if (order.length === 1) return name(order[0][0]);
    return order
      .slice(0, 2)
      .map(([s, n]) => `${name(s)} (${n})`)
      .join(" / ");
  }

  function noteCaption(t) {
    const due = D.notes.filter(([when]) => when <= t).map(([, text]) => text);
    return due.length ? "  ·  " + due.join("  ·  ") : "";
  }

  let legendKey = "";
  function showLegend(k) {
    const present = new Set();
    for (let i = 0; i < N; i++) present.add(stageOf[k * N + i]);
    const key = [...present].sort().join(",");
    if (key === legendKey) return;
    legendKey = key;
    const box = document.getElementById("legend");
    box.replaceChildren();
    D.legends.forEach((entries, s) => {
      const head = document.createElement("div");
      head.className = present.has(s) ? "stage now" : "stage";
      head.textContent = D.stage_names[s] || "states";
      box.appendChild(head);
      for (const [name, colour] of entries) {
        const row = document.createElement("div");
        row.className = "entry";
        const dot = document.createElement("span");
        dot.className = "dot";
        // robots of a group state wear their group's colour: show a few of them
        dot.style.background = name.endsWith("(by group)")
          ? "conic-gradient(#e41a1c 0 33%, #377eb8 0 66%, #4daf4a 0)"
          : colour;
        row.append(dot, document.createTextNode(name));
        box.appendChild(row);
      }
    });
  }

  function showDetails(k, t) {
    const i = selected;
    const neighbours = [];
    for (const [u, v] of linksAt(t).values()) {
      if (u === i) neighbours.push(v);
      else if (v === i) neighbours.push(u);
    }
    neighbours.sort((x, y) => x - y);
    const lines = [
      `robot ${i}`,
      `state ${D.state_labels[stateOf[k * N + i]]}`,
      `stage ${D.stage_names[stageOf[k * N + i]] || "-"}`,
      `at (${drawn[2 * i].toFixed(2)}, ${drawn[2 * i + 1].toFixed(2)})`,
      `linked to ${neighbours.length ? neighbours.join(", ") : "none"}`,
    ];
    if (msg) {
      const last = [];
      for (let j = msg.sent.length - 1; j >= 0 && last.length < 6; j--) {
        if (msg.sent[j] > t || (msg.from[j] !== i && msg.to[j] !== i)) continue;
        const dir = msg.from[j] === i ? `to ${msg.to[j]}` : `from ${msg.from[j]}`;
        const outcome = msg.done[j] <= t ? msg.outcomes[msg.outcome[j]] : "in flight";
        last.push(`${msg.sent[j].toFixed(2)} s ${msg.kinds[msg.kind[j]]} ${dir}: ${outcome}`);
      }
      lines.push("last messages:", ...(last.length ? last : ["none"]));
    } else {
      lines.push("(no message log: run with --messages)");
    }
    details.textContent = lines.join("\n");
  }

  // -- controls ---------------------------------------------------------------------------
  let last = null;
  function frame(stamp) {
    if (!playing) return;
    if (last !== null) {
      now += ((stamp - last) / 1000) * Number(speedBox.value);
      if (now >= t1 && looping) now = t0 + ((now - t0) % Math.max(t1 - t0, 1e-9));
      else if (now >= t1) {
        now = t1;
        setPlaying(false);
      }
    }
    last = stamp;
    draw();
    if (playing) requestAnimationFrame(frame);
  }

  function setPlaying(on) {
    if (on && now >= t1) now = t0;
    playing = on;
    playButton.textContent = on ? "pause" : "play";
    last = null;
    if (on) requestAnimationFrame(frame);
  }

  function seek(t) {
    now = Math.min(Math.max(Number(t), t0), t1);
    draw();
  }

  let dragging = false;
  slider.min = String(t0);
  slider.max = String(t1);
  slider.step = "any";
  slider.addEventListener("input", () => {
    dragging = true;
    seek(slider.value);
    dragging = false;
  });
  playButton.addEventListener("click", () => setPlaying(!playing));
  showLinks.addEventListener("change", draw);
  showMessages.addEventListener("change", draw);
  if (!msg) showMessages.disabled = true;
  document.addEventListener("keydown", (e) => {
    if (e.code === "Space") {
      e.preventDefault();
      setPlaying(!playing);
    }
  });
  canvas.addEventListener("click", (e) => {
    const box = canvas.getBoundingClientRect();
    const x = e.clientX - box.left;
    const y = e.clientY - box.top;
    let best = -1;
    let bestD = (view.radius + 4) ** 2;
    for (let i = 0; i < N; i++) {
      const d = (pixels[2 * i] - x) ** 2 + (pixels[2 * i + 1] - y) ** 2;
      if (d <= bestD) {
        best = i;
        bestD = d;
      }
    }
    selected = best;
    if (best < 0) details.textContent = "click a robot for its details";
    draw();
  });

  // stage markers on the timeline
  const marks = document.getElementById("marks");
  D.stage_marks.forEach(([t, name], j) => {
    const mark = document.createElement("div");
    mark.className = "mark";
    mark.style.top = `${12 * (j % 3)}px`; // three rows, so close stages stay readable
    mark.style.left = `${(100 * (t - t0)) / Math.max(t1 - t0, 1e-9)}%`;
    mark.title = `${name} from t = ${t.toFixed(1)} s`;
    mark.textContent = name;
    marks.appendChild(mark);
  });
  // a speed that plays the whole run in about half a minute
  const wanted = (t1 - t0) / 30;
  let bestOption = speedBox.options[0];
  for (const option of speedBox.options) {
    if (Math.abs(Math.log(Number(option.value) / wanted)) <
        Math.abs(Math.log(Number(bestOption.value) / wanted))) bestOption = option;
  }
  speedBox.value = bestOption.value;

  window.addEventListener("resize", resize);
  resize();

  // -- the hook that tests (and curious users) read ---------------------------------------
  window.swarmReplay = {
    robots: N,
    times: Array.from(times),
    seek,
    play: () => setPlaying(true),
    pause: () => setPlaying(false),
    select: (i) => {
      selected = i;
      draw();
    },
    details: () => details.textContent,
    now: () => now,
    drawn: () => Array.from({ length: N }, (_, i) => [drawn[2 * i], drawn[2 * i + 1]]),
    pixels: () => Array.from({ length: N }, (_, i) => [pixels[2 * i], pixels[2 * i + 1]]),
    radius: () => view.radius,
    // frames per second while playing for `ms` milliseconds
    fps: (ms) =>
      new Promise((resolve) => {
        seek(t0);
        looping = true;
        const before = framesDrawn;
        const start = performance.now();
        setPlaying(true);
        setTimeout(() => {
          const n = framesDrawn - before;
          looping = false;
          setPlaying(false);
          resolve((1000 * n) / (performance.now() - start));
        }, ms);
      }),
  };
})();
