// The Foxglove stream as any Foxglove client sees it: @foxglove/ws-protocol's FoxgloveClient.
import { createRequire } from "node:module";
const require = createRequire(import.meta.url);
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

export function streamTests({ Overstepd, freePort, until, test, assert }) {
  test("a Foxglove client subscribes and decodes SceneUpdate, FrameTransform and the cost channel", async () => {
    const d = new Overstepd({ port: await freePort() });
    try {
      await d.start();
      const client = new FoxgloveClient({ ws: new WebSocket(`ws://127.0.0.1:${d.port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
      const channels = new Map();
      const got = new Map();
      let info;
      client.on("serverInfo", (i) => { info = i; });
      client.on("advertise", (list) => {
        for (const ch of list) {
          channels.set(client.subscribe(ch.id), ch);
        }
      });
      client.on("message", ({ subscriptionId, timestamp, data }) => {
        const ch = channels.get(subscriptionId);
        const msg = JSON.parse(new TextDecoder().decode(data));
        if (!got.has(ch.topic)) got.set(ch.topic, { msg, timestamp, n: 0 });
        got.get(ch.topic).n++;
      });
      await until("robot, tf and costs messages", () => got.has("/robot/collision_model") && got.has("/tf") && got.has("/overstep/costs") && got.has("/scene/step_surfaces"), 20000);
      client.close();
      assert.match(info.name, /^overstepd /);
      const topics = [...channels.values()].map((c) => c.topic);
      for (const t of ["/robot/collision_model", "/tf", "/robot/balance", "/scene/obstacles", "/scene/step_surfaces", "/plan/footsteps", "/overstep/costs", "/overstep/timing", "/overstep/status"]) {
        assert.ok(topics.includes(t), `advertised ${t}`);
      }
      const robotCh = [...channels.values()].find((c) => c.topic === "/robot/collision_model");
      assert.equal(robotCh.schemaName, "foxglove.SceneUpdate");
      assert.equal(robotCh.encoding, "json");
      assert.equal(JSON.parse(robotCh.schema).type, "object");
      const scene = got.get("/robot/collision_model").msg;
      assert.equal(scene.entities.length, 1);
      const robot = scene.entities[0];
      assert.equal(robot.frame_id, "world");
      assert.ok(robot.spheres.length > 10, `robot spheres: ${robot.spheres.length}`);
      for (const s of robot.spheres) {
        assert.ok(s.size.x > 0 && s.size.x < 1, "sphere diameter");
        assert.ok(Number.isFinite(s.pose.position.z));
      }
      // The robot stands on the floor: its SSVs span from the feet to the head.
      const zs = robot.spheres.map((s) => s.pose.position.z);
      assert.ok(Math.min(...zs) < 0.2 && Math.max(...zs) > 1.0, `robot height range ${Math.min(...zs)}..${Math.max(...zs)}`);
      const tf = got.get("/tf").msg;
      assert.equal(tf.parent_frame_id, "world");
      assert.ok(tf.translation.z > 0.5, "base above the floor");
      const costs = got.get("/overstep/costs").msg;
      assert.ok(typeof costs.L_y === "number" && Object.keys(costs.terms).length > 0);
      assert.ok(got.get("/robot/collision_model").timestamp > 0n);
    } finally {
      await d.stop();
      d.cleanup();
    }
  });

  test("perception channels (tracked SSVs, surfaces, camera, foxglove.PointCloud) and per-step costs decode", async () => {
    const d = new Overstepd({ port: await freePort(), perception: true });
    try {
      await d.start();
      const client = new FoxgloveClient({ ws: new WebSocket(`ws://127.0.0.1:${d.port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
      const channels = new Map();
      const last = new Map();
      let cameraTf = null;
      client.on("advertise", (list) => { for (const ch of list) channels.set(client.subscribe(ch.id), ch); });
      client.on("message", ({ subscriptionId, data }) => {
        const ch = channels.get(subscriptionId);
        const msg = JSON.parse(new TextDecoder().decode(data));
        if (ch.topic === "/tf" && msg.child_frame_id === "camera") cameraTf = msg;
        if (ch.topic === "/perception/obstacles" && msg.entities.length === 0) return; // not yet confirmed
        last.set(ch.topic, msg);
      });
      await until("perception channels and a step's cost",
        () => ["/perception/obstacles", "/perception/step_surfaces", "/perception/camera", "/perception/depth", "/overstep/steps"].every((t) => last.has(t)) && cameraTf,
        120000, 200);
      client.close();
      const byTopic = new Map([...channels.values()].map((c) => [c.topic, c]));
      assert.equal(byTopic.get("/perception/depth").schemaName, "foxglove.PointCloud");
      assert.equal(byTopic.get("/perception/obstacles").schemaName, "foxglove.SceneUpdate");
      assert.equal(byTopic.get("/overstep/steps").schemaName, "overstep.StepCost");

      // The cloud: float32 x, y, z, at most dashboard.cloud_points (3000), all finite, near the camera.
      const cloud = last.get("/perception/depth");
      assert.equal(cloud.point_stride, 12);
      assert.deepEqual(cloud.fields.map((f) => [f.name, f.offset, f.type]), [["x", 0, 7], ["y", 4, 7], ["z", 8, 7]]);
      const bytes = Buffer.from(cloud.data, "base64");
      const n = bytes.length / 12;
      assert.ok(n > 100 && n <= 3000, `cloud points: ${n}`);
      const cam = cameraTf.translation;
      for (let i = 0; i < n; i++) {
        const x = bytes.readFloatLE(12 * i), y = bytes.readFloatLE(12 * i + 4), z = bytes.readFloatLE(12 * i + 8);
        assert.ok(Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(z));
        assert.ok(Math.hypot(x - cam.x, y - cam.y, z - cam.z) < 12, "a point within the sensor's range");
      }
      // The frustum: four rays and the far rectangle from the camera's position.
      const frustum = last.get("/perception/camera").entities[0];
      assert.equal(frustum.lines[0].type, 2);
      assert.equal(frustum.lines[0].points.length, 16);
      assert.ok(Math.abs(frustum.lines[0].points[0].x - cam.x) < 1e-4);
      // Tracked obstacles: SSV primitives, one colour per track id.
      const obstacles = last.get("/perception/obstacles").entities;
      const colourOf = new Map();
      for (const e of obstacles) {
        assert.match(e.id, /^obstacle\/\d+$/);
        const prims = [...e.spheres, ...e.cylinders, ...e.triangles];
        assert.ok(prims.length > 0, `${e.id} has SSV primitives`);
        const colours = new Set(prims.map((p) => JSON.stringify(p.color)));
        assert.equal(colours.size, 1, `${e.id} is one colour`);
        colourOf.set(e.id, [...colours][0]);
      }
      if (colourOf.size > 1) assert.ok(new Set(colourOf.values()).size > 1, "track ids are told apart by colour");
      assert.ok(last.get("/perception/step_surfaces").entities.length > 0, "perceived step surfaces (the floor at least)");
      // A step: its integrated cost, the evaluation's prediction, the evaluation time and budget.
      const step = last.get("/overstep/steps");
      assert.ok(step.duration > 0.1 && step.duration < 10, `step duration ${step.duration}`);
      assert.ok(step.cost >= 0 && Number.isFinite(step.cost));
      assert.ok(Object.keys(step.terms).length > 0);
      assert.ok(typeof step.predicted_planned === "number" && typeof step.predicted_run === "number", JSON.stringify(step));
      assert.ok(step.evaluation_budget > 0 && step.evaluation_time > 0);
      assert.ok(step.leg >= 0 && typeof step.kind === "string" && step.kind.length > 0);
    } finally {
      await d.stop();
      d.cleanup();
    }
  });
}
