// The studio page: controllers from /api/controllers, a timeline, and /api/compose played in BSRViewer.
(function () {
  "use strict";
  const $ = (id) => document.getElementById(id);
  const viewer = new BSRViewer($("viewer"));
  window.bsrViewer = viewer;
  const state = { controllers: [], timeline: [], busy: false };
  window.bsrStudio = state;

  function showError(message) { $("error").textContent = message || ""; }
  function showStatus(message) { $("status").textContent = message || ""; }

  function button(text, className, onClick) {
    const node = document.createElement("button");
    node.type = "button";
    node.textContent = text;
    node.className = className;
    node.addEventListener("click", onClick);
    return node;
  }

  function drawLibrary() {
    const figure = $("character").value;
    const list = $("library");
    list.textContent = "";
    for (const entry of state.controllers.filter((c) => c.character === figure || c.unplayable)) {
      const item = document.createElement("li");
      item.dataset.name = entry.name;
      const label = document.createElement("span");
      if (entry.unplayable) {  // a run folder the server cannot play: listed with its reason, never added
        item.className = "unplayable";
        label.textContent = `${entry.name} (cannot be played)`;
        label.title = entry.unplayable;
        item.append(label);
      } else {
        label.textContent = `${entry.name} (${entry.controller})`;
        label.title = entry.env_id;
        item.append(label, button("add", "add", () => { state.timeline.push(entry.name); drawTimeline(); }));
      }
      list.appendChild(item);
    }
  }

  function drawTimeline() {
    const list = $("timeline");
    list.textContent = "";
    state.timeline.forEach((name, k) => {
      const item = document.createElement("li");
      item.dataset.name = name;
      const label = document.createElement("span");
      label.textContent = `${k + 1}. ${name}`;
      item.append(label, button("remove", "remove", () => { state.timeline.splice(k, 1); drawTimeline(); }));
      list.appendChild(item);
    });
  }

  async function request(url, options) {
    const response = await fetch(url, options);
    const body = await response.json().catch(() => ({ error: `${response.status}: the server sent no JSON` }));
    if (!response.ok) throw new Error(body.error || `${response.status}`);
    return body;
  }

  async function compose() {
    if (state.busy) return;
    showError("");
    if (!state.timeline.length) { showError("The timeline is empty: add controllers first."); return; }
    state.busy = true;
    showStatus("simulating ...");
    const clicked = performance.now();
    try {
      const scene = await request("api/compose", {
        method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ composition: state.timeline }),
      });
      viewer.load(scene);
      viewer.setPlaying(true);
      state.lastScene = scene;
      state.lastSeconds = (performance.now() - clicked) / 1000;
      const fitness = scene.segments.map((s) => `${s.label} ${s.fitness.toFixed(4)}`).join(", ");
      showStatus(`playing in ${state.lastSeconds.toFixed(2)} s (${scene.timing.simulated} of ${scene.segments.length} segments simulated): ${fitness}`);
    } catch (error) {
      showStatus("");
      showError(error.message);
    } finally {
      state.busy = false;
    }
  }

  function save() {
    if (!state.timeline.length) { showError("Nothing to save: the timeline is empty."); return; }
    const blob = new Blob([JSON.stringify({ composition: state.timeline }, null, 1) + "\n"], { type: "application/json" });
    const link = document.createElement("a");
    link.href = URL.createObjectURL(blob);
    link.download = "composition.json";
    document.body.appendChild(link);
    link.click();
    link.remove();
    showStatus("saved composition.json: bsr-gym compose --composition composition.json");
  }

  $("compose").addEventListener("click", compose);
  $("clear").addEventListener("click", () => { state.timeline = []; drawTimeline(); showError(""); });
  $("save").addEventListener("click", save);
  $("character").addEventListener("change", drawLibrary);

  request("api/controllers").then((body) => {
    state.controllers = body.controllers;
    const figures = [...new Set(body.controllers.filter((c) => !c.unplayable).map((c) => c.character))].sort();
    for (const figure of figures) {
      const option = document.createElement("option");
      option.value = option.textContent = figure;
      $("character").appendChild(option);
    }
    $("character").value = figures.includes("rex") ? "rex" : figures[0];
    drawLibrary();
    drawTimeline();
    state.ready = true;
  }).catch((error) => showError(error.message));
})();
