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
}
