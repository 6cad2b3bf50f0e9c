#!/usr/bin/env node
// Reads a spacerobot-mj MCAP the way the Foxglove app does and exits non-zero on any problem.
//
//   node check_mcap.mjs run.mcap [--require /log] [--require /camera] [--quiet]
//
// /tf, /scene and /state are always required; --require adds topics that must be present with messages.
//
// Libraries: @mcap/core McapIndexedReader (needs the summary and footer a closed file has),
// @mcap/support (zstd/lz4 WASM decompressors, protobufjs from the embedded FileDescriptorSet),
// @foxglove/schemas (the official field lists that foxglove.* schemas must match).
// Checks: indexed open; every required topic present with messages; protobuf schemas decode; foxglove.*
// schema names official and their fields match @foxglove/schemas; every message decodes; log time =
// publish time = message timestamp; log times non-decreasing per topic; /tf frames cover /scene frames;
// /scene primitives have positive sizes and colours in [0, 1] (triangle lists: whole triangles); /camera is h264 Annex B with SPS+PPS+IDR
// on its first frame and on every IDR; /state values finite; metadata and attachments readable.

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";
import foxgloveJsonSchemas from "@foxglove/schemas/jsonschema.js";

const REQUIRED_TOPICS = ["/tf", "/scene", "/state"];
const EXPECTED_SCHEMA = {
  "/tf": "foxglove.FrameTransforms",
  "/scene": "foxglove.SceneUpdate",
  "/log": "foxglove.Log",
  "/camera": "foxglove.CompressedVideo",
  "/state": "spacerobot.State",
};
const NS = 1_000_000_000n;

const problems = [];
const problem = (msg) => {
  if (problems.length < 50) console.error(`PROBLEM: ${msg}`);
  problems.push(msg);
};

function stampNs(ts) {
  if (ts == null) return undefined;
  return BigInt(ts.seconds ?? 0) * NS + BigInt(ts.nanos ?? 0);
}

function officialSchemas() {
  const byName = new Map();
  for (const value of Object.values(foxgloveJsonSchemas)) {
    if (value && typeof value === "object" && typeof value.title === "string") byName.set(value.title, value);
  }
  return byName;
}

function checkOfficialFields(type, jsonSchema, name) {
  const protoFields = new Set(Object.keys(type.fields));
  const officialFields = new Set(Object.keys(jsonSchema.properties ?? {}));
  for (const f of officialFields) if (!protoFields.has(f)) problem(`${name}: field ${f} missing from embedded schema`);
  for (const f of protoFields) if (!officialFields.has(f)) problem(`${name}: field ${f} is not in the official schema`);
}

function nalTypes(data) {
  const types = [];
  for (let i = 0; i + 3 < data.length; i++) {
    if (data[i] === 0 && data[i + 1] === 0 && data[i + 2] === 1) {
      types.push(data[i + 3] & 0x1f);
      i += 2;
    }
  }
  return types;
}

function allFinite(obj, path, where) {
  if (typeof obj === "number") {
    if (!Number.isFinite(obj)) problem(`${where}: ${path} = ${obj}`);
  } else if (Array.isArray(obj)) {
    obj.forEach((v, i) => allFinite(v, `${path}[${i}]`, where));
  } else if (obj && typeof obj === "object") {
    for (const [k, v] of Object.entries(obj)) allFinite(v, path ? `${path}.${k}` : k, where);
  }
}

const checkers = {
  "/tf": (msg, logTime, ctx) => {
    if (!msg.transforms?.length) problem(`/tf @${logTime}: no transforms`);
    for (const tr of msg.transforms ?? []) {
      if (!tr.child_frame_id || !tr.parent_frame_id) problem(`/tf @${logTime}: transform without frame ids`);
      if (stampNs(tr.timestamp) !== logTime) problem(`/tf @${logTime}: ${tr.child_frame_id} stamp != log time`);
      ctx.tfFrames.add(tr.child_frame_id);
      ctx.tfFrames.add(tr.parent_frame_id);
      const q = tr.rotation ?? {};
      const n = Math.hypot(q.x ?? 0, q.y ?? 0, q.z ?? 0, q.w ?? 0);
      if (Math.abs(n - 1) > 1e-6) problem(`/tf @${logTime}: ${tr.child_frame_id} quaternion norm ${n}`);
    }
  },
  "/scene": (msg, logTime, ctx) => {
    if (!msg.entities?.length) problem(`/scene @${logTime}: no entities`);
    for (const e of msg.entities ?? []) {
      if (stampNs(e.timestamp) !== logTime) problem(`/scene @${logTime}: entity ${e.id} stamp != log time`);
      if (!e.frame_id || e.id !== e.frame_id) problem(`/scene: entity ${e.id} frame_id ${e.frame_id}`);
      if (!e.frame_locked) problem(`/scene: entity ${e.id} not frame-locked`);
      ctx.sceneFrames.add(e.frame_id);
      const prims = [...(e.cubes ?? []), ...(e.spheres ?? []), ...(e.cylinders ?? [])];
      const triangles = e.triangles ?? [];
      if (!prims.length && !triangles.length) problem(`/scene: entity ${e.id} has no primitives`);
      for (const t of triangles) {
        const n = t.points?.length ?? 0;
        if (!n || n % 3) problem(`/scene: ${e.id} triangle list of ${n} points`);
        for (const c of ["r", "g", "b", "a"]) {
          const v = t.color?.[c] ?? 0;
          if (!(v >= 0 && v <= 1)) problem(`/scene: ${e.id} triangle colour ${c} = ${v}`);
        }
      }
      for (const p of prims) {
        const s = p.size ?? {};
        if (!((s.x ?? 0) > 0 && (s.y ?? 0) > 0 && (s.z ?? 0) > 0)) problem(`/scene: ${e.id} primitive size ${JSON.stringify(s)}`);
        for (const c of ["r", "g", "b", "a"]) {
          const v = p.color?.[c] ?? 0;
          if (!(v >= 0 && v <= 1)) problem(`/scene: ${e.id} colour ${c} = ${v}`);
        }
      }
    }
  },
  "/log": (msg, logTime) => {
    if (stampNs(msg.timestamp) !== logTime) problem(`/log @${logTime}: stamp != log time`);
    if (!msg.message) problem(`/log @${logTime}: empty message`);
  },
  "/camera": (msg, logTime, ctx) => {
    if (stampNs(msg.timestamp) !== logTime) problem(`/camera @${logTime}: stamp != log time`);
    if (msg.format !== "h264") problem(`/camera: format ${msg.format}`);
    if (msg.frame_id !== "camera") problem(`/camera: frame_id ${msg.frame_id}`);
    const types = nalTypes(msg.data ?? new Uint8Array());
    if (!types.length) problem(`/camera @${logTime}: no Annex B start code`);
    const idr = types.includes(5);
    if ((idr || ctx.cameraFrames === 0) && !(types.includes(7) && types.includes(8) && idr)) {
      problem(`/camera @${logTime}: keyframe/first frame without SPS+PPS+IDR (NAL types ${types})`);
    }
    ctx.cameraFrames += 1;
  },
  "/state": (msg, logTime) => {
    if (stampNs(msg.timestamp) !== logTime) problem(`/state @${logTime}: stamp != log time`);
    allFinite(msg, "", `/state @${logTime}`);
  },
};

async function main() {
  const args = process.argv.slice(2);
  const quiet = args.includes("--quiet");
  const required = [...REQUIRED_TOPICS];
  const files = [];
  for (let i = 0; i < args.length; i++) {
    if (args[i] === "--require") required.push(args[++i]);
    else if (!args[i].startsWith("--")) files.push(args[i]);
  }
  if (files.length !== 1) {
    console.error("usage: node check_mcap.mjs FILE.mcap [--require /topic] [--quiet]");
    process.exit(2);
  }
  const handle = await open(files[0], "r");
  const readable = {
    size: async () => BigInt((await handle.stat()).size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      const { bytesRead } = await handle.read(buf, 0, Number(length), Number(offset));
      if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });

  const official = officialSchemas();
  const typesByChannel = new Map();
  const topics = new Map();
  for (const [id, ch] of reader.channelsById) {
    topics.set(ch.topic, id);
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema) {
      problem(`${ch.topic}: no schema`);
      continue;
    }
    if (ch.messageEncoding !== "protobuf" || schema.encoding !== "protobuf") {
      problem(`${ch.topic}: encoding ${ch.messageEncoding}/${schema.encoding}, expected protobuf`);
      continue;
    }
    if (EXPECTED_SCHEMA[ch.topic] && EXPECTED_SCHEMA[ch.topic] !== schema.name) {
      problem(`${ch.topic}: schema ${schema.name}, expected ${EXPECTED_SCHEMA[ch.topic]}`);
    }
    try {
      const type = protobufFromBinaryDescriptor(schema.data).lookupType(schema.name);
      if (schema.name.startsWith("foxglove.")) {
        const js = official.get(schema.name);
        if (!js) problem(`${ch.topic}: ${schema.name} is not an official Foxglove schema`);
        else checkOfficialFields(type, js, schema.name);
      }
      typesByChannel.set(id, type);
    } catch (err) {
      problem(`${ch.topic}: schema ${schema.name} does not load: ${err.message}`);
    }
  }
  for (const t of required) if (!topics.has(t)) problem(`topic ${t} missing`);

  const ctx = { tfFrames: new Set(), sceneFrames: new Set(), cameraFrames: 0 };
  const counts = new Map();
  const lastTime = new Map();
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const ch = reader.channelsById.get(m.channelId);
    const topic = ch.topic;
    counts.set(topic, (counts.get(topic) ?? 0) + 1);
    if (m.logTime !== m.publishTime) problem(`${topic}: log time ${m.logTime} != publish time ${m.publishTime}`);
    if (lastTime.has(topic) && m.logTime < lastTime.get(topic)) problem(`${topic}: log time decreases at ${m.logTime}`);
    lastTime.set(topic, m.logTime);
    const type = typesByChannel.get(m.channelId);
    if (!type) continue;
    let msg;
    try {
      msg = type.toObject(type.decode(m.data), { longs: String, defaults: true, arrays: true });
    } catch (err) {
      problem(`${topic} @${m.logTime}: decode failed: ${err.message}`);
      continue;
    }
    checkers[topic]?.(msg, m.logTime, ctx);
  }
  for (const t of required) if (topics.has(t) && !counts.get(t)) problem(`topic ${t} has no messages`);
  for (const f of ctx.sceneFrames) {
    if (f !== "world" && !ctx.tfFrames.has(f)) problem(`/scene frame ${f} has no /tf transform`);
  }
  const stats = reader.statistics;
  let total = 0;
  for (const c of counts.values()) total += c;
  if (stats && BigInt(total) !== stats.messageCount) problem(`read ${total} messages, statistics say ${stats.messageCount}`);

  const metadata = [];
  for await (const md of reader.readMetadata()) metadata.push(md);
  const attachments = [];
  for await (const a of reader.readAttachments({ validateCrcs: true })) attachments.push(a);
  const chunkCompression = [...new Set(reader.chunkIndexes.map((c) => c.compression))];
  await handle.close();

  if (!quiet || problems.length) {
    const topicSummary = [...counts].map(([t, n]) => `${t}=${n}`).join(" ");
    console.log(`${files[0]}: ${total} messages (${topicSummary}); chunks ${reader.chunkIndexes.length} ` +
      `(${chunkCompression.join(",")}); metadata ${metadata.map((m) => `${m.name}[${m.metadata.size}]`).join(",")}; ` +
      `attachments ${attachments.map((a) => `${a.name}(${a.mediaType}, ${a.data.length} B)`).join(",")}; ` +
      `library "${reader.header.library}"`);
  }
  if (problems.length) {
    console.error(`FAIL: ${problems.length} problem(s)`);
    process.exit(1);
  }
  console.log("OK");
}

main().catch((err) => {
  console.error(`FAIL: ${err.stack ?? err}`);
  process.exit(1);
});
