// The bsr-gym motion viewer: a scene of bsr_gym.viewer.scene played in WebGL (three.js, window.BSRThree).
// One class, BSRViewer, used by the standalone HTML file and by the studio. z is up, as in PyBullet.
(function () {
  "use strict";
  const T = window.BSRThree;
  const SPEEDS = [0.25, 0.5, 1, 2, 4];
  const FOOT_COLORS = [0x2b7bb9, 0xc0392b, 0x27ae60, 0x8e44ad];

  function element(tag, attributes, parent) {
    const node = document.createElement(tag);
    Object.assign(node, attributes || {});
    if (parent) parent.appendChild(node);
    return node;
  }

  function line(points, color) {
    const geometry = new T.BufferGeometry();
    geometry.setAttribute("position", new T.BufferAttribute(new Float32Array(points.flat()), 3));
    return new T.Line(geometry, new T.LineBasicMaterial({ color }));
  }

  class BSRViewer {
    // root: an element that gets the canvas and the controls; the scene comes with load().
    constructor(root) {
      this.root = root;
      root.classList.add("bsr-viewer");
      this.stage = element("div", { className: "bsr-stage" }, root);
      this.renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      this.renderer.setPixelRatio(window.devicePixelRatio || 1);
      this.canvas = this.renderer.domElement;
      this.stage.appendChild(this.canvas);
      this.camera = new T.PerspectiveCamera(45, 1, 0.01, 500);
      this.camera.up.set(0, 0, 1);
      this.controls = new T.OrbitControls(this.camera, this.canvas);
      this.controls.enableDamping = false;
      this.world = new T.Scene();
      this.world.background = new T.Color(0xeef2f5);
      this.world.add(new T.HemisphereLight(0xffffff, 0x8899aa, 1.6));
      const sun = new T.DirectionalLight(0xffffff, 1.4);
      sun.position.set(3, -4, 6);
      this.world.add(sun);
      const ground = new T.Mesh(new T.PlaneGeometry(200, 200), new T.MeshStandardMaterial({ color: 0xdfe5ea }));
      ground.position.z = -0.003;
      this.world.add(ground);
      this.world.add(this.grid(20, 0.5, 0x8d9aa6));
      this.content = new T.Group();
      this.world.add(this.content);
      this.buildControls();
      this.frame = 0;
      this.time = 0;
      this.playing = false;
      this.speed = 1;
      this.scene = null;
      this.ready = false;
      this.last = null;
      new ResizeObserver(() => this.resize()).observe(this.stage);
      this.resize();
      requestAnimationFrame((t) => this.tick(t));
    }

    // Lines every `step` m from -half to half in x and in y, on the ground (z = 0), drawn as
    // segments a cell long: software WebGL (SwiftShader) drops long lines that reach far outside the view.
    grid(half, step, color) {
      const points = [];
      const n = Math.round(2 * half / step);
      for (let i = 0; i <= n; i++) {
        for (let j = 0; j < n; j++) {
          const v = -half + i * step, a = -half + j * step, b = a + step;
          points.push(v, a, 0, v, b, 0, a, v, 0, b, v, 0);
        }
      }
      const geometry = new T.BufferGeometry();
      geometry.setAttribute("position", new T.BufferAttribute(new Float32Array(points), 3));
      return new T.LineSegments(geometry, new T.LineBasicMaterial({ color }));
    }

    buildControls() {
      const bar = element("div", { className: "bsr-controls" }, this.root);
      this.playButton = element("button", { className: "bsr-play", textContent: "Play", type: "button" }, bar);
      this.playButton.addEventListener("click", () => this.setPlaying(!this.playing));
      this.scrub = element("input", { className: "bsr-scrub", type: "range", min: 0, max: 0, step: 1, value: 0 }, bar);
      this.scrub.addEventListener("input", () => { this.setPlaying(false); this.setFrame(Number(this.scrub.value)); });
      this.clock = element("span", { className: "bsr-clock", textContent: "0.00 s" }, bar);
      const speed = element("select", { className: "bsr-speed", title: "speed" }, bar);
      for (const s of SPEEDS) element("option", { value: s, textContent: s + "x", selected: s === 1 }, speed);
      speed.addEventListener("change", () => { this.speed = Number(speed.value); });
      this.toggles = {};
      for (const [name, label] of [["com", "centre of mass"], ["feet", "feet"], ["footfalls", "footfalls"], ["follow", "follow"]]) {
        const box = element("label", { className: "bsr-toggle" }, bar);
        this.toggles[name] = element("input", { type: "checkbox", checked: name !== "feet", name }, box);
        box.appendChild(document.createTextNode(" " + label));
        this.toggles[name].addEventListener("change", () => this.showOverlays());
      }
      this.panel = element("div", { className: "bsr-panel" }, this.root);
    }

    // A scene (the JSON of bsr_gym.viewer.scene.motion_scene) replaces what is shown.
    load(scene) {
      this.content.clear();
      this.scene = scene;
      this.nFrames = scene.frames.length;
      this.scrub.max = Math.max(0, this.nFrames - 1);
      this.bodies = scene.kind === "mass_spring" ? this.buildLattice(scene) : this.buildFigure(scene);
      this.overlays = this.buildOverlays(scene);
      this.showOverlays();
      this.writePanel(scene);
      this.frameCamera(scene);
      this.setFrame(0);
      this.ready = true;
    }

    buildFigure(scene) {
      const links = [];
      for (let k = 0; k < scene.n_links; k++) {
        const group = new T.Group();
        group.matrixAutoUpdate = true;
        this.content.add(group);
        links.push(group);
      }
      for (const shape of scene.shapes) {
        const material = new T.MeshStandardMaterial({ color: shape.color, roughness: 0.6 });
        let geometry;
        if (shape.kind === "capsule") geometry = new T.CapsuleGeometry(shape.radius, Math.max(shape.length - 2 * shape.radius, 1e-3), 6, 12);
        else if (shape.kind === "cylinder") geometry = new T.CylinderGeometry(shape.radius, shape.radius, shape.length, 16);
        else if (shape.kind === "box") geometry = new T.BoxGeometry(...shape.size);
        else geometry = new T.SphereGeometry(shape.radius, 16, 12);
        const mesh = new T.Mesh(geometry, material);
        // three.js builds capsules and cylinders along y; PyBullet's run along z
        if (shape.kind === "capsule" || shape.kind === "cylinder") geometry.rotateX(Math.PI / 2);
        mesh.position.set(...shape.position);
        mesh.quaternion.set(...shape.quaternion);
        links[shape.link].add(mesh);
      }
      return { links };
    }

    buildLattice(scene) {
      const material = new T.MeshStandardMaterial({ color: 0x3fa34d, roughness: 0.5 });
      const n = scene.frames[0].length / 3;
      const masses = [];
      for (let k = 0; k < n; k++) {
        const sphere = new T.Mesh(new T.SphereGeometry(scene.radius, 16, 12), material);
        this.content.add(sphere);
        masses.push(sphere);
      }
      const geometry = new T.BufferGeometry();
      geometry.setAttribute("position", new T.BufferAttribute(new Float32Array(scene.springs.length * 6), 3));
      const springs = new T.LineSegments(geometry, new T.LineBasicMaterial({ color: 0x1e5e28 }));
      this.content.add(springs);
      return { masses, springs };
    }

    buildOverlays(scene) {
      const overlays = { com: new T.Group(), feet: new T.Group(), footfalls: new T.Group() };
      if (scene.com.length > 1) overlays.com.add(line(scene.com, 0x222222));
      if (scene.feet) {
        for (let f = 0; f < scene.feet[0].length; f++) {
          overlays.feet.add(line(scene.feet.map((frame) => frame[f]), FOOT_COLORS[f % FOOT_COLORS.length]));
        }
      }
      this.markers = [];
      for (const fall of scene.footfalls) {
        const marker = new T.Mesh(new T.CylinderGeometry(0.025, 0.025, 0.004, 16),
          new T.MeshStandardMaterial({ color: FOOT_COLORS[fall.foot % FOOT_COLORS.length] }));
        marker.geometry.rotateX(Math.PI / 2);
        marker.position.set(fall.position[0], fall.position[1], 0.002);
        marker.userData.time = fall.time;
        overlays.footfalls.add(marker);
        this.markers.push(marker);
      }
      for (const group of Object.values(overlays)) this.content.add(group);
      return overlays;
    }

    showOverlays() {
      if (!this.overlays) return;
      for (const name of ["com", "feet", "footfalls"]) this.overlays[name].visible = this.toggles[name].checked;
    }

    writePanel(scene) {
      this.panel.textContent = "";
      element("h2", { textContent: scene.title }, this.panel);
      for (const segment of scene.segments) {
        const box = element("div", { className: "bsr-segment" }, this.panel);
        element("h3", { textContent: `${segment.label} (${segment.env_id})` }, box);
        const table = element("table", {}, box);
        for (const [key, value] of Object.entries(segment)) {
          if (typeof value !== "number" || ["first_frame", "frames", "start_time"].includes(key)) continue;
          const row = element("tr", {}, table);
          element("th", { textContent: key }, row);
          element("td", { textContent: Number.isInteger(value) ? String(value) : value.toFixed(4), className: "bsr-" + key }, row);
        }
      }
    }

    frameCamera(scene) {
      const points = scene.com;
      const low = [Infinity, Infinity, Infinity], high = [-Infinity, -Infinity, -Infinity];
      for (const c of points) for (let a = 0; a < 3; a++) { low[a] = Math.min(low[a], c[a]); high[a] = Math.max(high[a], c[a]); }
      const centre = low.map((v, a) => (v + high[a]) / 2);
      // the figure reaches about half a metre around its centre of mass: from the ground to above
      // its highest point, and along its path, all in view
      const top = high[2] + 0.5;
      const span = Math.max(1.0, high[0] - low[0] + 0.6, high[1] - low[1] + 0.6, 1.3 * top);
      this.controls.target.set(centre[0], centre[1], top / 2);
      this.camera.position.set(centre[0] + 0.6 * span, centre[1] - 1.2 * span, top / 2 + 0.7 * span);
      this.controls.update();
    }

    setFrame(k) {
      if (!this.scene) return;
      k = Math.max(0, Math.min(this.nFrames - 1, Math.round(k)));
      const moved = k !== this.frame;
      this.frame = k;
      this.time = k * this.scene.frame_time;
      const row = this.scene.frames[k];
      if (this.scene.kind === "mass_spring") {
        this.bodies.masses.forEach((m, i) => m.position.set(row[3 * i], row[3 * i + 1], row[3 * i + 2]));
        const array = this.bodies.springs.geometry.attributes.position.array;
        this.scene.springs.forEach(([a, b], s) => {
          for (let q = 0; q < 3; q++) { array[6 * s + q] = row[3 * a + q]; array[6 * s + 3 + q] = row[3 * b + q]; }
        });
        this.bodies.springs.geometry.attributes.position.needsUpdate = true;
      } else {
        this.bodies.links.forEach((group, i) => {
          group.position.set(row[7 * i], row[7 * i + 1], row[7 * i + 2]);
          group.quaternion.set(row[7 * i + 3], row[7 * i + 4], row[7 * i + 5], row[7 * i + 6]);
        });
      }
      for (const marker of this.markers) marker.visible = marker.userData.time <= this.time + 1e-9;
      if (this.toggles.follow.checked && moved) {
        const c = this.scene.com[k], t = this.controls.target;
        const shift = new T.Vector3(c[0] - t.x, c[1] - t.y, 0);
        t.add(shift);
        this.camera.position.add(shift);
        this.controls.update();
      }
      this.scrub.value = k;
      this.clock.textContent = this.time.toFixed(2) + " s";
      this.root.dataset.frame = k;
    }

    setPlaying(on) {
      if (on && this.frame >= this.nFrames - 1) this.setFrame(0);
      this.playing = on;
      this.playButton.textContent = on ? "Pause" : "Play";
      this.last = null;
    }

    resize() {
      const width = this.stage.clientWidth || 640, height = this.stage.clientHeight || 420;
      this.renderer.setSize(width, height, false);
      this.camera.aspect = width / height;
      this.camera.updateProjectionMatrix();
    }

    tick(now) {
      if (this.playing && this.scene) {
        if (this.last !== null) {
          const target = this.time + ((now - this.last) / 1000) * this.speed;
          const k = Math.floor(target / this.scene.frame_time + 1e-9);
          if (k >= this.nFrames - 1) { this.setFrame(this.nFrames - 1); this.setPlaying(false); }
          else { this.setFrame(k); this.time = target; }
        }
        this.last = now;
      }
      this.controls.update();
      this.renderer.render(this.world, this.camera);
      requestAnimationFrame((t) => this.tick(t));
    }
  }

  window.BSRViewer = BSRViewer;
})();
