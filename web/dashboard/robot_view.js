// The robot in 3D (three.js): the bodies of the daemon's model file (GET /api/model) as
// their boxes, capsules and spheres, posed from each frame of the push channel by the
// model's own forward kinematics (as daemon/odometry.cpp computes them): the joint
// angles from the servo readings, the torso's attitude from the IMU, its place on the
// floor from the daemon's odometry, the lowest point on the floor. The floor, the target,
// the obstacles and the walked path; a sphere at each servo coloured by its temperature
// or load; faulty joints marked (a red ring: injected; the body it moves orange:
// diagnosed). The world is the model's: z up, the robot facing -y at the start.

import {
  AmbientLight, BoxGeometry, BufferAttribute, BufferGeometry, CapsuleGeometry, Color, DirectionalLight, GridHelper,
  Group, Line, LineBasicMaterial, Matrix4, Mesh, MeshBasicMaterial, MeshLambertMaterial, PerspectiveCamera, PlaneGeometry,
  Scene, SphereGeometry, TorusGeometry, Vector3, WebGLRenderer,
} from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const PATH_POINTS = 20000;
const AMBIENT_C = 25;
const HOT_C = 70;  // the servos' thermal shutdown (models/elvina.json)

// Blue (cool, idle) to red (hot, at stall) for a value 0..1.
export function heatColour(x) {
  const t = Math.min(1, Math.max(0, x));
  return new Color().setHSL((1 - t) * 0.66, 0.85, 0.5);
}

function vec(a) {
  return new Vector3(a[0] || 0, a[1] || 0, a[2] || 0);
}

// The geometry of a shape of the model file, centred, in the body's (world) axes.
function shapeGeometry(shape) {
  const s = shape.size || [];
  if (shape.kind === "box") return new BoxGeometry(s[0], s[1], s[2]);
  if (shape.kind === "sphere") return new SphereGeometry(s[0], 20, 14);
  // capsule: radius, length between the cap centres, along z (three's is along y)
  const g = new CapsuleGeometry(s[0], s[1], 6, 16);
  g.rotateX(Math.PI / 2);
  return g;
}

// The lowest z of a shape's extreme points under `m` (a body's pose).
function lowestZ(shape, centre, m, scratch) {
  const s = shape.size || [];
  let low = Infinity;
  const at = (x, y, z) => {
    scratch.set(centre.x + x, centre.y + y, centre.z + z).applyMatrix4(m);
    low = Math.min(low, scratch.z);
  };
  if (shape.kind === "box") {
    for (const x of [-s[0] / 2, s[0] / 2]) for (const y of [-s[1] / 2, s[1] / 2]) for (const z of [-s[2] / 2, s[2] / 2]) at(x, y, z);
  } else if (shape.kind === "sphere") {
    at(0, 0, 0);
    low -= s[0];
  } else {
    at(0, 0, -s[1] / 2);
    at(0, 0, s[1] / 2);
    low -= s[0];
  }
  return low;
}

// Whether WebGL here is a software renderer (SwiftShader, llvmpipe: a headless browser or
// a machine without a GPU): then the view draws without multisampling and at fewer pixels,
// the difference between 5 and 25 pictures a second on two busy cores.
function softwareWebGL() {
  try {
    const gl = document.createElement("canvas").getContext("webgl2") || document.createElement("canvas").getContext("webgl");
    if (!gl) return false;
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
    gl.getExtension("WEBGL_lose_context")?.loseContext();
    return /swiftshader|llvmpipe|software/i.test(name);
  } catch {
    return false;
  }
}

export class RobotView {
  constructor(container) {
    this.container = container;
    this.colourBy = "temperature";
    this.rendered = 0;
    this.renderMs = 0;  // time spent drawing, for the curious (window.regaitDashboard)
    this.software = softwareWebGL();
    this.renderer = new WebGLRenderer({ antialias: !this.software, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(this.software ? 0.75 : Math.min(window.devicePixelRatio || 1, 2));
    container.append(this.renderer.domElement);
    this.scene = new Scene();
    this.scene.background = new Color(0xdfe6ee);
    this.camera = new PerspectiveCamera(40, 1, 0.01, 50);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(0.55, 0.45, 0.4);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0, 0.12);
    // Drawn at most once per animation frame, and only when something changed: a frame
    // of the stream or the controls only mark the picture dirty, so a slow device draws
    // fewer pictures instead of falling behind the stream.
    this.dirty = true;
    this.controls.addEventListener("change", () => {
      this.dirty = true;
    });
    const loop = () => {
      if (this.dirty) {
        this.dirty = false;
        const t0 = performance.now();
        this.renderer.render(this.scene, this.camera);
        this.renderMs += performance.now() - t0;
        ++this.rendered;
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
    this.controls.update();

    this.scene.add(new AmbientLight(0xffffff, 0.9));
    const sun = new DirectionalLight(0xffffff, 1.6);
    sun.position.set(1, 1.5, 3);
    this.scene.add(sun);
    const floor = new Mesh(new PlaneGeometry(8, 8), new MeshLambertMaterial({ color: 0xf4f1ea }));
    this.scene.add(floor);
    const grid = new GridHelper(8, 80, 0xb8b2a6, 0xd8d3c8);
    grid.rotateX(Math.PI / 2);
    grid.position.z = 0.0005;
    this.scene.add(grid);

    const positions = new Float32Array(PATH_POINTS * 3);
    this.pathGeometry = new BufferGeometry();
    this.pathGeometry.setAttribute("position", new BufferAttribute(positions, 3));
    this.pathGeometry.setDrawRange(0, 0);
    this.path = new Line(this.pathGeometry, new LineBasicMaterial({ color: 0x2454d6 }));
    this.path.frustumCulled = false;
    this.scene.add(this.path);
    this.pathCount = 0;

    this.robot = new Group();
    this.scene.add(this.robot);
    this.world = new Group();  // target, obstacles
    this.scene.add(this.world);
    this.model = null;

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, true);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    this.dirty = true;
  }

  // The model as GET /api/model gives it (the model file's format, servos inline).
  setModel(model) {
    this.robot.clear();
    this.world.clear();
    this.model = model;
    const bodies = model.bodies;
    const index = new Map(bodies.map((b, i) => [b.name, i]));
    const torsoName = (model.sensors && model.sensors.imu && model.sensors.imu.body) || model.torso || bodies[0].name;
    this.torso = index.get(torsoName);
    this.torsoCentre = vec(bodies[this.torso].position);
    this.joints = model.joints.map((j) => ({
      name: j.name,
      parent: index.get(j.parent),
      child: index.get(j.child),
      anchor: vec(j.anchor),
      axis: vec(j.axis).normalize(),
      neutral: j.servo.neutral_units,
      radPerUnit: j.servo.rad_per_unit,
      direction: j.servo.direction,
      start: j.start_units,
    }));
    // parents first, from the torso outwards (breadth-first over the tree)
    const reached = new Set([this.torso]);
    this.order = [];
    for (let grew = true; grew;) {
      grew = false;
      this.joints.forEach((j, k) => {
        if (reached.has(j.parent) && !reached.has(j.child)) {
          reached.add(j.child);
          this.order.push(k);
          grew = true;
        }
      });
    }
    this.bodies = bodies.map((b) => {
      const group = new Group();
      group.matrixAutoUpdate = false;
      const material = new MeshLambertMaterial({ color: b.foot ? 0x5b6475 : 0x9aa5b8 });
      const shapes = [b.shape, ...(b.extra_geoms || [])];
      const meshes = [];
      for (const shape of shapes) {
        const mesh = new Mesh(shapeGeometry(shape), material);
        mesh.position.copy(vec(b.position)).add(vec(shape.offset || [0, 0, 0]));
        group.add(mesh);
        meshes.push({ shape, centre: mesh.position.clone() });
      }
      this.robot.add(group);
      return { group, material, meshes, attached: reached.has(index.get(b.name)) };
    });
    const servoGeometry = new SphereGeometry(0.0085, 14, 10);
    const ringGeometry = new TorusGeometry(0.02, 0.003, 8, 24);
    this.servos = this.joints.map(() => {
      const marker = new Mesh(servoGeometry, new MeshBasicMaterial({ color: 0x3355ff }));
      marker.matrixAutoUpdate = false;
      const ring = new Mesh(ringGeometry, new MeshBasicMaterial({ color: 0xe00000 }));
      ring.matrixAutoUpdate = false;
      ring.visible = false;
      this.robot.add(marker, ring);
      return { marker, ring };
    });
    const scene = model.scene || {};
    if (scene.target) {
      const t = new Mesh(new SphereGeometry(scene.target.radius || 0.03, 24, 16),
                         new MeshLambertMaterial({ color: scene.target.colour || "red", emissive: 0x330000 }));
      t.position.copy(vec(scene.target.position));
      this.world.add(t);
    }
    for (const o of scene.obstacles || []) {
      const box = new Mesh(new BoxGeometry(o.size[0], o.size[1], o.size[2]), new MeshLambertMaterial({ color: 0x8d8d8d }));
      box.position.copy(vec(o.position));
      this.world.add(box);
    }
    this.start = this.torsoCentre.clone();
    this.lastTorso = null;
    this.pose(this.joints.map((j) => j.start), [0, 0, 0], null, [], new Array(this.joints.length).fill(AMBIENT_C),
              new Array(this.joints.length).fill(0));
  }

  // The joint angles (servo units), the IMU's roll, pitch, yaw (rad), the odometry's
  // forward and lateral travel (m; null: in place), faults [{target, kind, source}].
  pose(units, imu, odometry, faults, temperatures, loads) {
    if (!this.model) return;
    const rel = this.bodies.map(() => new Matrix4());
    const rotate = new Matrix4(), shift = new Matrix4(), back = new Matrix4();
    for (const k of this.order) {
      const j = this.joints[k];
      const angle = j.direction * (units[k] - j.neutral) * j.radPerUnit;
      shift.makeTranslation(j.anchor.x, j.anchor.y, j.anchor.z);
      rotate.makeRotationAxis(j.axis, Number.isFinite(angle) ? angle : 0);
      back.makeTranslation(-j.anchor.x, -j.anchor.y, -j.anchor.z);
      rel[j.child].copy(rel[j.parent]).multiply(shift).multiply(rotate).multiply(back);
    }
    // the IMU's attitude (robot axes: forward, left, up) in the world's (forward = -y)
    const [roll, pitch, yaw] = imu || [0, 0, 0];
    const robotR = new Matrix4().makeRotationZ(yaw).multiply(new Matrix4().makeRotationY(pitch))
                                 .multiply(new Matrix4().makeRotationX(roll));
    const p = new Matrix4().set(0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1);
    const attitude = p.clone().transpose().multiply(robotR).multiply(p);
    const centred = attitude.multiply(new Matrix4().makeTranslation(-this.torsoCentre.x, -this.torsoCentre.y, -this.torsoCentre.z));
    // lowest point of the robot on the floor
    const scratch = new Vector3(), pose = new Matrix4();
    let low = Infinity;
    this.bodies.forEach((b, i) => {
      if (!b.attached) return;
      pose.copy(centred).multiply(rel[i]);
      for (const m of b.meshes) low = Math.min(low, lowestZ(m.shape, m.centre, pose, scratch));
    });
    const torso = new Vector3(this.start.x + (odometry ? odometry.lateral_m : 0),
                              this.start.y - (odometry ? odometry.forward_m : 0), Number.isFinite(low) ? -low : this.start.z);
    const world = new Matrix4().makeTranslation(torso.x, torso.y, torso.z).multiply(centred);
    const diagnosed = new Set(), injected = new Set();
    for (const f of faults || []) (f.source === "injected" ? injected : diagnosed).add(f.target);
    this.bodies.forEach((b, i) => {
      b.group.matrix.copy(world).multiply(rel[i]);
      b.group.matrixWorldNeedsUpdate = true;
    });
    this.joints.forEach((j, k) => {
      const at = j.anchor.clone().applyMatrix4(new Matrix4().copy(world).multiply(rel[j.parent]));
      const s = this.servos[k];
      s.marker.matrix.makeTranslation(at.x, at.y, at.z);
      s.marker.matrixWorldNeedsUpdate = true;
      const value = this.colourBy === "load" ? Math.abs(loads[k] || 0) : ((temperatures[k] || AMBIENT_C) - AMBIENT_C) / (HOT_C - AMBIENT_C);
      s.marker.material.color.copy(heatColour(value));
      // the ring in the plane of the joint's rotation
      const axis = j.axis.clone().transformDirection(new Matrix4().copy(world).multiply(rel[j.parent]));
      const m = new Matrix4().lookAt(new Vector3(0, 0, 0), axis, Math.abs(axis.z) > 0.9 ? new Vector3(1, 0, 0) : new Vector3(0, 0, 1));
      s.ring.matrix.copy(m).setPosition(at);
      s.ring.matrixWorldNeedsUpdate = true;
      s.ring.visible = injected.has(j.name);
      this.bodies[j.child].material.emissive.setHex(diagnosed.has(j.name) ? 0xd06000 : 0x000000);
    });
    // the walked path and a camera that follows the robot
    if (odometry) {
      const last = this.pathCount > 0 ? this.pathCount - 1 : -1;
      const a = this.pathGeometry.attributes.position.array;
      if (last < 0 || Math.hypot(a[last * 3] - torso.x, a[last * 3 + 1] - torso.y) > 0.004) {
        if (this.pathCount >= PATH_POINTS) {
          a.copyWithin(0, 3 * (PATH_POINTS / 2));
          this.pathCount = PATH_POINTS / 2;
        }
        a.set([torso.x, torso.y, 0.002], this.pathCount * 3);
        ++this.pathCount;
        this.pathGeometry.setDrawRange(0, this.pathCount);
        this.pathGeometry.attributes.position.needsUpdate = true;
      }
    }
    if (this.lastTorso) {
      const d = new Vector3(torso.x - this.lastTorso.x, torso.y - this.lastTorso.y, 0);
      this.camera.position.add(d);
      this.controls.target.add(d);
      this.controls.update();
    }
    this.lastTorso = torso;
    this.render();
  }

  // A new daemon (or odometry reset): the path starts again.
  resetPath() {
    this.pathCount = 0;
    this.pathGeometry.setDrawRange(0, 0);
  }
}
