// The 3D view: foxglove.SceneUpdate entities (spheres, cylinders, cubes, lines, triangles) per
// topic, foxglove.PointCloud (float32 x, y, z; coloured by height), world z up, orbit and follow
// cameras, a floor that reports clicks (new goal).
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const unitSphere = new THREE.SphereGeometry(0.5, 16, 12);
const unitCylinder = new THREE.CylinderGeometry(0.5, 0.5, 1, 16, 1, true).rotateX(Math.PI / 2); // axis z
const unitCube = new THREE.BoxGeometry(1, 1, 1);
const materials = new Map();

function material(c, kind = "mesh") {
  const key = `${kind}:${c.r.toFixed(3)},${c.g.toFixed(3)},${c.b.toFixed(3)},${c.a.toFixed(3)}`;
  let m = materials.get(key);
  if (!m) {
    const color = new THREE.Color(c.r, c.g, c.b);
    const transparent = c.a < 0.999;
    m = kind === "line"
      ? new THREE.LineBasicMaterial({ color, transparent, opacity: c.a })
      : new THREE.MeshLambertMaterial({ color, transparent, opacity: c.a, side: THREE.DoubleSide, depthWrite: !transparent });
    materials.set(key, m);
  }
  return m;
}

function applyPose(obj, pose) {
  obj.position.set(pose.position.x, pose.position.y, pose.position.z);
  obj.quaternion.set(pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w);
}

function buildEntity(e) {
  const g = new THREE.Group();
  g.name = e.id;
  for (const s of e.spheres) {
    const m = new THREE.Mesh(unitSphere, material(s.color));
    applyPose(m, s.pose);
    m.scale.set(s.size.x, s.size.y, s.size.z);
    g.add(m);
  }
  for (const c of e.cylinders) {
    const m = new THREE.Mesh(unitCylinder, material(c.color));
    applyPose(m, c.pose);
    m.scale.set(c.size.x, c.size.y, c.size.z);
    g.add(m);
  }
  for (const c of e.cubes) {
    const m = new THREE.Mesh(unitCube, material(c.color));
    applyPose(m, c.pose);
    m.scale.set(c.size.x, c.size.y, c.size.z);
    g.add(m);
  }
  for (const l of e.lines) {
    const geo = new THREE.BufferGeometry().setFromPoints(l.points.map((p) => new THREE.Vector3(p.x, p.y, p.z)));
    const Kind = l.type === 1 ? THREE.LineLoop : l.type === 2 ? THREE.LineSegments : THREE.Line;
    const obj = new Kind(geo, material(l.color, "line"));
    applyPose(obj, l.pose);
    obj.userData.owned = true;
    g.add(obj);
  }
  for (const t of e.triangles) {
    const pos = new Float32Array(t.points.length * 3);
    t.points.forEach((p, i) => pos.set([p.x, p.y, p.z], i * 3));
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    geo.computeVertexNormals();
    const m = new THREE.Mesh(geo, material(t.color));
    applyPose(m, t.pose);
    m.userData.owned = true;
    g.add(m);
  }
  return g;
}

function disposeGroup(g) {
  g.traverse((o) => { if (o.userData.owned && o.geometry) o.geometry.dispose(); });
}

export class SceneView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x15181c);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.05, 200);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(-2.5, -3.5, 2.6);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.set(1.0, 0, 0.7);
    this.controls.update();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.4);
    sun.position.set(3, -4, 8);
    this.scene.add(sun);
    const grid = new THREE.GridHelper(20, 40, 0x556070, 0x2c333b);
    grid.rotateX(Math.PI / 2);
    this.scene.add(grid);
    this.floor = new THREE.Mesh(new THREE.PlaneGeometry(200, 200), new THREE.MeshBasicMaterial({ visible: false }));
    this.scene.add(this.floor);
    this.topics = new Map(); // topic -> { root, entities: Map }
    this.pending = new Map(); // topic -> SceneUpdate not yet applied
    this.pendingClouds = new Map(); // topic -> PointCloud not yet applied
    this.follow = false;
    this.base = null;
    this.raycaster = new THREE.Raycaster();
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
    // Redraw when something changed, at most ~30 times a second and leaving the page at least
    // twice a frame's render time for everything else (a software renderer must not starve the
    // message handling: the stream would queue up in the browser).
    this.dirty = true;
    this.controls.addEventListener("change", () => { this.dirty = true; });
    let last = 0, cost = 0;
    this.frames = 0;
    this.renderMs = 0; // total time spent drawing
    const loop = (now) => {
      if ((this.dirty || this.pending.size || this.pendingClouds.size) && now - last > Math.max(30, 3 * cost)) {
        this.dirty = false;
        const t0 = performance.now();
        this.render();
        last = performance.now();
        cost = 0.7 * cost + 0.3 * (last - t0);
        this.frames++;
        this.renderMs += last - t0;
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  resize() {
    this.dirty = true;
    const w = this.canvas.clientWidth || 1, h = this.canvas.clientHeight || 1;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  topic(name) {
    let t = this.topics.get(name);
    if (!t) {
      t = { root: new THREE.Group(), entities: new Map() };
      this.scene.add(t.root);
      this.topics.set(name, t);
    }
    return t;
  }

  setVisible(name, visible) {
    this.topic(name).root.visible = visible;
    this.dirty = true;
  }

  // Updates are applied at the next animation frame, the latest per topic (a slow renderer skips
  // intermediate ones instead of falling behind the stream).
  sceneUpdate(name, msg) {
    const prev = this.pending.get(name);
    if (prev && msg.deletions.length === 0 && prev.deletions.length === 0) {
      // Merge entity updates (same ids replace): keep other entities of the earlier message.
      const ids = new Set(msg.entities.map((e) => e.id));
      msg = { deletions: [], entities: [...prev.entities.filter((e) => !ids.has(e.id)), ...msg.entities] };
    }
    this.pending.set(name, msg);
  }

  applyUpdate(name, msg) {
    const t = this.topic(name);
    for (const d of msg.deletions) {
      for (const [id, g] of t.entities) {
        if (d.type === 1 || id === d.id) {
          t.root.remove(g);
          disposeGroup(g);
          t.entities.delete(id);
        }
      }
    }
    for (const e of msg.entities) {
      const old = t.entities.get(e.id);
      if (old) {
        t.root.remove(old);
        disposeGroup(old);
      }
      const g = buildEntity(e);
      t.root.add(g);
      t.entities.set(e.id, g);
    }
  }

  // foxglove.PointCloud with FLOAT32 x, y, z fields (base64 data in JSON), in its pose's frame.
  pointCloud(name, msg) {
    this.pendingClouds.set(name, msg);
  }

  applyCloud(name, msg) {
    const t = this.topic(name);
    const bytes = Uint8Array.from(atob(msg.data), (c) => c.charCodeAt(0));
    const view = new DataView(bytes.buffer);
    const off = Object.fromEntries(msg.fields.filter((f) => f.type === 7).map((f) => [f.name, f.offset]));
    if (off.x === undefined || off.y === undefined || off.z === undefined || !msg.point_stride) return;
    const n = Math.floor(bytes.length / msg.point_stride);
    const pos = new Float32Array(n * 3), col = new Float32Array(n * 3);
    const c = new THREE.Color();
    for (let i = 0; i < n; i++) {
      const b = i * msg.point_stride;
      const z = view.getFloat32(b + off.z, true);
      pos[3 * i] = view.getFloat32(b + off.x, true);
      pos[3 * i + 1] = view.getFloat32(b + off.y, true);
      pos[3 * i + 2] = z;
      c.setHSL(0.66 - 0.66 * Math.min(1, Math.max(0, z / 1.5)), 0.85, 0.55); // blue (floor) .. red (1.5 m)
      col.set([c.r, c.g, c.b], 3 * i);
    }
    let pts = t.entities.get("cloud");
    if (!pts) {
      pts = new THREE.Points(new THREE.BufferGeometry(), new THREE.PointsMaterial({ size: 0.025, vertexColors: true }));
      pts.userData.owned = true;
      t.root.add(pts);
      t.entities.set("cloud", pts);
    }
    pts.geometry.dispose();
    pts.geometry = new THREE.BufferGeometry();
    pts.geometry.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    pts.geometry.setAttribute("color", new THREE.BufferAttribute(col, 3));
    if (msg.pose) applyPose(pts, msg.pose);
    t.points = n;
  }

  // Removes everything drawn (replay: before seeking).
  clear() {
    for (const t of this.topics.values()) {
      for (const g of t.entities.values()) {
        t.root.remove(g);
        disposeGroup(g);
      }
      t.entities.clear();
    }
    this.pending.clear();
    this.pendingClouds.clear();
    this.base = null;
    this.dirty = true;
  }

  frameTransform(msg) {
    if (msg.child_frame_id !== "base") return; // the camera's frame is drawn by its frustum
    const p = msg.translation;
    const prev = this.base;
    this.base = new THREE.Vector3(p.x, p.y, p.z);
    if (this.follow && prev) {
      const d = this.base.clone().sub(prev);
      this.camera.position.add(d);
      this.controls.target.add(d);
      this.dirty = true;
    }
  }

  setFollow(on) {
    this.follow = on;
    if (on && this.base) {
      const offset = this.camera.position.clone().sub(this.controls.target);
      this.controls.target.copy(this.base);
      this.camera.position.copy(this.base).add(offset);
    }
  }

  // World point of the floor (z = 0) under a click, or null.
  floorPoint(ev) {
    const r = this.canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
    this.raycaster.setFromCamera(ndc, this.camera);
    const hit = this.raycaster.intersectObject(this.floor)[0];
    return hit ? hit.point : null;
  }

  render() {
    for (const [name, msg] of this.pending) this.applyUpdate(name, msg);
    this.pending.clear();
    for (const [name, msg] of this.pendingClouds) this.applyCloud(name, msg);
    this.pendingClouds.clear();
    this.controls.update();
    this.renderer.render(this.scene, this.camera);
  }
}
